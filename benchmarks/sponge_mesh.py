"""The sponge's mesh resolution: cost of a servo iteration and contour accuracy.

    python -m benchmarks.sponge_mesh [--poses 3] [--output OUT.json]

For each resolution (cells along length, width, thickness) the `sponge` scenario's
station (gantry, projected sensor) moves the gripper to the same seeded poses (within
+-2 cm and +-0.2 rad of the start), lets the sponge settle (0.6 s) and records its
contour; the finest mesh is the reference. Reports, per resolution, the mean and max
distance (px) of the contour samples from the finest mesh's, and the wall time of one
servo iteration (1/30 s of simulated time, measured over 10 iterations held at the
last pose). The default mesh is the coarsest within 0.5 px mean of the finest.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from diagrams.cli import OneLineErrorParser
from diagrams.scenario import load_scenario
from diagrams.station import OpenLoop, make_station

RESOLUTIONS = ([4, 3, 1], [6, 4, 1], [6, 4, 2], [8, 5, 2], [8, 6, 1], [10, 7, 1], [12, 8, 1],
               [12, 8, 2], [12, 8, 3])


def contours_at(cells, poses: np.ndarray, settle: float = 0.6) -> tuple[np.ndarray, float]:
    """Settled contours (m x 2K) of the sponge meshed with ``cells`` at each pose, and the
    wall seconds of one servo iteration."""
    scenario = load_scenario("sponge")
    scenario.object.cells = list(cells)
    scenario.validate()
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
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=3)
    parser.add_argument("--output", type=Path, default=None)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    if args.poses < 1:
        parser.error("--poses must be >= 1")
    r0 = load_scenario("sponge").initial_pose_array()
    rng = np.random.default_rng(2026)
    poses = r0 + rng.uniform(-1, 1, (args.poses, 3)) * [0.02, 0.02, 0.2]
    measured = {}
    for cells in tqdm(RESOLUTIONS[::-1], desc="sponge meshes", disable=args.quiet):
        measured[tuple(cells)] = contours_at(cells, poses)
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
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps({"rows": rows, "coarsest_within_0_5_px": default,
                                           "poses": poses.tolist()}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
