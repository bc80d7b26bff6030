"""Rendered-and-extracted contours against the projected ground truth.

    python -m benchmarks.vision_accuracy [--poses 12] [--robot gantry|lwr] [--objects ...]
        [--tracking ideal|marker]

For each object (box, L-plate, cable) and camera (top-down; tilted and rolled), the
robot (default the gantry, which hides nothing; ``--robot lwr`` puts the arm between
camera and object as on the real set-up) visits seeded random poses; at each,
after settling, the rendered image's extracted contour is compared point by point
with the exact projection. Prints mean / median / max
per-point error in pixels (640x480).
"""

import sys

import numpy as np

from diagrams.cli import OneLineErrorParser
from diagrams.scenario import load_scenario
from diagrams.station import OpenLoop, make_station
from systems.contour_sampling import START_RULES

TILTED = {  # camera position, target, up: looking from the front-right, rolled
    "box": ([0.6, -0.5, 0.9], [0.05, 0.0, 0.0], [0.5, 1.0, 0.0]),
    "l_shape": ([0.6, -0.5, 0.9], [0.0, 0.0, 0.0], [0.5, 1.0, 0.0]),
    "cable": ([0.3, -0.7, 0.9], [-0.15, -0.05, 0.0], [0.3, 1.0, 0.0]),
}
TILTED["box_marker"], TILTED["cable_marker"] = TILTED["box"], TILTED["cable"]
RANGES = {"box": (0.08, 0.35), "l_shape": (0.08, 0.35), "cable": (0.05, 0.4),
          "box_marker": (0.08, 0.35), "cable_marker": (0.05, 0.4)}
DEFAULT_OBJECTS = ("box", "l_shape", "cable")


def point_errors(name: str, tilted: bool, poses: int, seed: int = 0,
                 robot: str | None = "gantry", tracking: str | None = None,
                 contour_start: str = "ray") -> np.ndarray:
    scenario = load_scenario(name, robot=robot, sensor="rendered")
    scenario.contour_start = contour_start
    if tracking is not None:
        scenario.sensor.tracking = tracking
    if tilted:
        scenario.camera.position, scenario.camera.target, scenario.camera.up = TILTED[name]
    loop = OpenLoop(make_station(scenario))
    translation, rotation = RANGES[name]
    rng = np.random.default_rng(seed)
    errors = []
    for _ in range(poses):
        pose = scenario.initial_pose_array() + rng.uniform(-1, 1, 3) * [translation,
                                                                         translation, rotation]
        loop.move_to(pose, 0.3)
        difference = (loop.read("contour") - loop.read("true_contour")).reshape(-1, 2)
        errors.append(np.linalg.norm(difference, axis=1))
    return np.concatenate(errors)


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.vision_accuracy",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=12)
    parser.add_argument("--robot", choices=("gantry", "lwr"), default=None,
                        help="default: the gantry, or the scenario's for *_marker")
    parser.add_argument("--objects", nargs="+", choices=tuple(TILTED), default=DEFAULT_OBJECTS,
                        help="scenarios; box_marker and cable_marker: the LWR with the "
                             "L-shaped tool and marker tracking")
    parser.add_argument("--tracking", choices=("ideal", "marker"), default=None,
                        help="end-effector pixel: projected (ideal) or the detected marker "
                             "(default: the scenario's)")
    parser.add_argument("--contour-start", choices=START_RULES, default="ray",
                        help="where closed contours start: the paper's ray (default) or the "
                             "smooth harmonic start")
    args = parser.parse_args(argv)
    print(f"{'object':8} {'camera':16} {'mean px':>8} {'median':>8} {'max':>8} {'lost':>5}")
    for name in args.objects:
        for tilted in (False, True):
            robot = args.robot or (None if name.endswith("_marker") else "gantry")
            e = point_errors(name, tilted, args.poses, robot=robot, tracking=args.tracking,
                             contour_start=args.contour_start)
            lost = int(np.isnan(e).sum() / 50)
            e = e[np.isfinite(e)]
            print(f"{name:8} {'tilted + rolled' if tilted else 'top-down':16} "
                  f"{e.mean():8.3f} {np.median(e):8.3f} {e.max():8.3f} {lost:5d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
