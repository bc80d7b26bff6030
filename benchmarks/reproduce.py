"""Reproduce the paper's experiments (Sect. 5, 6), and ours beyond it, and write a report.

    python -m benchmarks.reproduce [NAME ...] --output DIR [--quick]

Measures the named experiments (default: all), merges their numbers into
``DIR/results.json`` (the other experiments' numbers there are kept) and renders
``DIR/report.md`` from that file; figures go to ``DIR/*.png``. The experiments are in
``benchmarks.experiments``: the feature and estimator analyses (``features``), the servo
comparisons and sweeps (``comparisons``), the sponge (``sponge``), all under the paper
profile and both readings of its control normalisation, and our default loop
(``ours``). ``python -m benchmarks.tables`` renders the report and the docs' tables from
the committed results again (and ``--check`` tells whether they agree). ``--quick`` runs
a reduced version of each (for the test suite): fewer shapes, motions, targets and
iterations.
"""

import contextlib
import json
import sys
from pathlib import Path

from benchmarks.cluster import add_cluster_arguments, sweep_cluster
from benchmarks.experiments import (
    cable_occlusions,
    cameras,
    comparisons,
    depth_bound,
    dofs,
    faults,
    features,
    occlusion_floor,
    occlusions,
    ours,
    regression,
    spatial,
    sponge,
)
from diagrams.cli import (
    OneLineErrorParser,
    count,
    description,
    path_text,
    show_progress,
    writable_directory,
)
from diagrams.results import strict_json, write_atomically

EXPERIMENTS = {experiment.name: experiment
               for module in (features, comparisons, sponge, ours, faults, spatial, dofs,
                              cameras, occlusions, occlusion_floor, depth_bound, cable_occlusions,
                              regression)
               for experiment in module.EXPERIMENTS}
#: Options of experiments that take them: experiment -> (argparse dest, keyword).
OPTIONS = {"target_sweeps": ("sweep_targets", "targets")}


def render_report(results: dict) -> str:
    """report.md from the numbers of results.json: every experiment there, in the
    registry's order, each section's parts in turn."""
    blocks = ["# Reproduction report",
              "Generated from `results.json` (`python -m benchmarks.reproduce` after it "
              "measures, `python -m benchmarks.tables` from the committed file); not edited "
              "by hand."]
    for name, experiment in EXPERIMENTS.items():
        if name in results:
            blocks += [markdown for _, markdown in experiment.render(results[name])]
    return "\n\n".join(blocks) + "\n"


def write_results(output: Path, results: dict) -> None:
    """results.json (strict JSON) and report.md, each atomically."""
    text = json.dumps(strict_json(results), indent=1, allow_nan=False)
    write_atomically(output / "results.json", lambda path: path.write_text(text))
    report = render_report(results)
    write_atomically(output / "report.md", lambda path: path.write_text(report))


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.reproduce",
                                description=description(__doc__))
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"experiments to run (default: all): {sorted(EXPERIMENTS)}")
    parser.add_argument("--output", type=path_text, required=True,
                        help="report directory (results.json there is merged into)")
    parser.add_argument("--quick", action="store_true", help="reduced version (tests)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--sweep-targets", type=count(1), default=50,
                        help="targets per cell of target_sweeps (default: 50)")
    add_cluster_arguments(parser)  # the sweeps' and method comparisons' cases
    parser.add_argument("--check", action="store_true",
                        help="check the flags and the output folder, list what would run, "
                             "measure nothing")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(EXPERIMENTS))
    if unknown:
        parser.error(f"unknown experiment(s) {unknown}; choose from {sorted(EXPERIMENTS)}")
    try:
        writable_directory(args.output, "--output")
        previous = args.output / "results.json"
        results = json.loads(previous.read_text()) if previous.is_file() else {}
    except (ValueError, OSError) as error:
        parser.error(f"--output {args.output}: {' '.join(str(error).split())}")
    if args.check:
        print("would measure: " + ", ".join(args.names or list(EXPERIMENTS)) +
              f"; merge into {args.output / 'results.json'}")
        return 0
    with contextlib.ExitStack() as stack:
        try:  # one client for everything
            stack.enter_context(sweep_cluster(args.workers, args.scheduler))
        except ValueError as error:
            parser.error(str(error))
        for name in args.names or list(EXPERIMENTS):
            dest, keyword = OPTIONS.get(name, (None, None))
            options = {keyword: getattr(args, dest)} if dest else {}
            results[name] = EXPERIMENTS[name].run(args.output, args.quick,
                                                  show_progress(args.quiet), **options)
            write_results(args.output, results)  # what is measured is kept
    print(f"report: {args.output / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
