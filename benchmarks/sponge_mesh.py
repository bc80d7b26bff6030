"""The sponge's mesh resolution: cost of a servo iteration and contour accuracy.

    python -m benchmarks.sponge_mesh [--poses 3] [--output OUT.json] [--set KEY.PATH=VALUE ...]

For each resolution (cells along length, width, thickness) the `sponge` scenario's
station (gantry, projected sensor) moves the gripper to the same seeded poses (within
+-2 cm and +-0.2 rad of the start), lets the sponge settle (0.6 s) and records its
contour; the finest mesh is the reference. Reports, per resolution, the mean and max
distance (px) of the contour samples from the finest mesh's, and the wall time of one
servo iteration (1/30 s of simulated time, measured over 10 iterations held at the
last pose). The default mesh is the coarsest within 0.5 px mean of the finest.
"""

import sys
import time

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.common import table
from diagrams.cli import (
    OneLineErrorParser,
    add_scenario_arguments,
    count,
    description,
    path_text,
    print_check,
    scenario_overrides,
    show_progress,
    writable_file,
)
from diagrams.overrides import Override
from diagrams.results import write_json_atomically
from diagrams.scenario import load_scenario
from diagrams.station import OpenLoop, make_station

RESOLUTIONS = ([4, 3, 1], [6, 4, 1], [6, 4, 2], [8, 5, 2], [8, 6, 1], [10, 7, 1], [12, 8, 1],
               [12, 8, 2], [12, 8, 3])


def contours_at(cells, poses: np.ndarray, settle: float = 0.6,
                overrides=()) -> tuple[np.ndarray, float]:
    """Settled contours (m x 2K) of the sponge meshed with ``cells`` at each pose, and the
    wall seconds of one servo iteration."""
    scenario = load_scenario("sponge", [*overrides, Override.set(f"object.cells={list(cells)}")])
    loop = OpenLoop(make_station(scenario))
    contours = []
    for pose in poses:
        loop.move_to(pose, settle)
        contours.append(loop.read("contour"))
    start = time.perf_counter()
    loop.move_to(poses[-1], 10 * scenario.servo.period)
    return np.array(contours), (time.perf_counter() - start) / 10


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.sponge_mesh",
                                     description=description(__doc__))
    parser.add_argument("--poses", type=count(1), default=3,
                        help="seeded poses (default: 3)")
    parser.add_argument("--output", type=path_text, default=None, metavar="FILE.json",
                        help="also write the rows as JSON (default: none)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_scenario_arguments(parser)
    args = parser.parse_args(argv)
    try:
        if args.output is not None:
            writable_file(args.output, "--output")
        overrides = scenario_overrides(args)
        sponge = load_scenario("sponge", overrides)
        r0 = sponge.initial_pose_array()
    except ValueError as error:
        parser.error(str(error).splitlines()[0])
    if args.check:
        print_check(sponge, [override.origin for override in overrides])
        return 0
    rng = np.random.default_rng(2026)
    poses = r0 + rng.uniform(-1, 1, (args.poses, 3)) * [0.02, 0.02, 0.2]
    measured = {}
    quiet = not show_progress(args.quiet)
    for cells in tqdm(RESOLUTIONS[::-1], desc="sponge meshes", disable=quiet):
        measured[tuple(cells)] = contours_at(cells, poses, overrides=overrides)
    reference = measured[tuple(RESOLUTIONS[-1])][0]
    rows = []
    for cells in RESOLUTIONS:
        contours, seconds = measured[tuple(cells)]
        distance = np.linalg.norm((contours - reference).reshape(len(poses), -1, 2), axis=2)
        rows.append({"cells": cells, "vertices": int(np.prod(np.add(cells, 1))),
                     "mean_px": float(distance.mean()), "max_px": float(distance.max()),
                     "iteration_ms": 1e3 * seconds})
    default = next(row["cells"] for row in rows if row["mean_px"] < 0.5)
    print(f"{'cells':>10} {'vertices':>8} {'mean px':>8} {'max px':>8} {'ms / iteration':>15}")
    for row in rows:
        print(f"{str(row['cells']):>10} {row['vertices']:8d} {row['mean_px']:8.3f} "
              f"{row['max_px']:8.3f} {row['iteration_ms']:15.0f}")
    print(f"coarsest within 0.5 px mean of the finest: {default}")
    if args.output:
        write_json_atomically(args.output, {"rows": rows, "coarsest_within_0_5_px": default,
                                            "poses": poses.tolist()})
    return 0


def render(numbers: dict) -> list[tuple[str, str]]:
    """The docs' table of an ``--output`` file (``benchmarks.tables``)."""
    default = numbers["coarsest_within_0_5_px"]
    rows = [[" x ".join(map(str, row["cells"])) + (" (default)" if row["cells"] == default
                                                   else ""),
             row["vertices"], f"{row['mean_px']:.2f}", f"{row['max_px']:.2f}",
             f"{row['iteration_ms']:.0f}"] for row in numbers["rows"]]
    return [("table", table(["cells", "vertices", "mean px", "max px", "ms / iteration"],
                            rows)),
            ("default", f"The default is the coarsest within 0.5 px mean of the finest: "
                        f"{' x '.join(map(str, default))}.")]


if __name__ == "__main__":
    sys.exit(main())
