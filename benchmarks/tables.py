"""Render the docs' results tables from the committed results files, or check them.

    python -m benchmarks.tables            # rewrite them
    python -m benchmarks.tables --check    # exit 1 and name every table that disagrees

Every results table in ``docs/`` (and the README) sits between two markers::

    <!-- table: results.json target_sweeps.table -->
    ...                       (generated: do not edit)
    <!-- end table -->

naming a results file in ``docs/results/`` and a part of one of its sections: for
``results.json`` (``benchmarks.reproduce``) an experiment and a part of its rendered
section; for the other files the renderers in ``RENDERERS``. ``docs/results/report.md``
is rendered from ``results.json`` whole. The test suite runs ``--check``.
"""

import json
import re
import sys
from pathlib import Path

from benchmarks import planar_reference, real_images, servo_step, sponge_mesh, vision_accuracy
from benchmarks.reproduce import EXPERIMENTS, render_report
from diagrams.cli import OneLineErrorParser, description

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results"
MARKER = re.compile(r"(<!-- table: (\S+) (\S+) -->\n)(.*?)(<!-- end table -->)", re.DOTALL)
#: Renderers of the results files other than results.json, by the start of the file's
#: name: function(numbers) returning (part name, markdown) pairs.
RENDERERS = {"speed": servo_step.render, "vision_accuracy": vision_accuracy.render,
             "sponge_mesh": sponge_mesh.render, "real_images": real_images.render,
             "planar_reference": planar_reference.render}


def ranges_table() -> str:
    """Every parameter's range, from the config classes' ``RANGES`` (not a results file:
    the code is the source)."""
    from benchmarks.experiments.common import table
    from diagrams.cable import Cable
    from diagrams.cable_3d import Cable3d
    from diagrams.gantry import Gantry
    from diagrams.kuka_arm import Arm, ContactArm
    from diagrams.objects import Box
    from diagrams.occluder import OccluderConfig
    from diagrams.rendering import CameraConfig
    from diagrams.scenario import Scenario, WorkspaceConfig
    from diagrams.sponge import Sponge
    from systems.ranges import range_rows
    from systems.servo_config import ServoConfig

    rows = [row for kind, prefix in (
        (Scenario, ""), (ServoConfig, "servo."), (WorkspaceConfig, "workspace."),
        (CameraConfig, "camera."),
        (Gantry, "robot: !Gantry "), (Arm, "robot: !Arm "), (ContactArm, "contact_arm."),
        (OccluderConfig, "occluder."),
        (Box, "object: !Box / !LPlate "), (Cable, "object: !Cable "),
        (Cable3d, "object: !Cable3d "), (Sponge, "object: !Sponge "))
        for row in range_rows(kind, prefix)]
    return table(["parameter", "range", "why / unit"], rows)


def rendered_part(file: str, key: str, cache: dict) -> str:
    """The markdown of ``key`` (``section.part``) of results file ``file`` (``code``: of
    the code itself, e.g. ``code ranges.table``)."""
    if file == "code" and key == "ranges.table":
        return ranges_table()
    if file not in cache:
        path = RESULTS / file
        if not path.is_file():
            raise ValueError(f"docs table {file} {key}: no results file {path}")
        cache[file] = json.loads(path.read_text())
    section, _, part = key.partition(".")
    numbers = cache[file]
    if file == "results.json" and section not in numbers:
        raise ValueError(f"docs table {file} {key}: {file} has no {section!r}")
    if file == "results.json":
        parts = dict(EXPERIMENTS[section].render(numbers[section]))
    else:
        render = next((render for prefix, render in RENDERERS.items()
                       if file.startswith(prefix)), None)
        if render is None:
            raise ValueError(f"docs table {file} {key}: no renderer for {file} (one of "
                             f"{sorted(RENDERERS)})")
        parts = dict(render(numbers))
    if part not in parts:
        raise ValueError(f"docs table {file} {key}: no part {part!r} (one of {sorted(parts)})")
    return parts[part]


def render_documents(root: Path = ROOT) -> dict[Path, str]:
    """{path: its new text} of every markdown file with tables, and of the report."""
    cache, texts = {}, {}
    for path in sorted([root / "README.md", *(root / "docs").rglob("*.md")]):
        if path == RESULTS / "report.md":
            continue
        text = path.read_text()

        def fill(match):
            return (f"{match.group(1)}{rendered_part(match.group(2), match.group(3), cache)}"
                    f"\n{match.group(5)}")

        texts[path] = MARKER.sub(fill, text)
    if (RESULTS / "results.json").is_file():
        texts[RESULTS / "report.md"] = render_report(
            json.loads((RESULTS / "results.json").read_text()))
    return texts


def stale(root: Path = ROOT) -> list[Path]:
    """The files whose tables disagree with their results files."""
    return [path for path, text in render_documents(root).items()
            if not path.is_file() or path.read_text() != text]


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.tables",
                                description=description(__doc__))
    parser.add_argument("--check", action="store_true",
                        help="change nothing; exit 1 naming the files whose tables disagree")
    args = parser.parse_args(argv)
    if not (ROOT / "README.md").is_file():
        parser.error(f"the docs and their tables are in a clone of the repository; this is an "
                     f"installed package ({ROOT} has no README.md or docs/ to render or check)")
    try:
        if args.check:
            outdated = stale()
            for path in outdated:
                print(f"{path.relative_to(ROOT)}: its tables disagree with docs/results "
                      "(python -m benchmarks.tables)")
            return 1 if outdated else 0
        for path, text in render_documents().items():
            if not path.is_file() or path.read_text() != text:
                path.write_text(text)
                print(f"rendered {path.relative_to(ROOT)}")
    except ValueError as error:
        parser.error(str(error))
    return 0


if __name__ == "__main__":
    sys.exit(main())
