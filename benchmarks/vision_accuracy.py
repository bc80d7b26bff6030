"""Rendered-and-extracted contours against the projected ground truth.

    python -m benchmarks.vision_accuracy [--poses 12] [--robot gantry|arm] [--objects ...]
        [--tracking ideal|marker] [--json FILE] [--set KEY.PATH=VALUE ...]

For each object (box, L-plate, cable) and camera (top-down; tilted and rolled), the
robot (default the gantry, which hides nothing; ``--robot arm`` puts the arm between
camera and object as on the real set-up) visits seeded random poses; at each,
after settling, the rendered image's extracted contour is compared point by point
with the exact projection. Prints mean / median / max per-point error in pixels
(640x480) and, with ``--json``, writes them (``render`` makes the docs' table of them).
"""

import sys

import numpy as np

from benchmarks.experiments.common import table
from diagrams.cli import (
    OneLineErrorParser,
    add_scenario_arguments,
    count,
    description,
    path_text,
    print_check,
    scenario_overrides,
    writable_file,
)
from diagrams.overrides import Override
from diagrams.results import write_json_atomically
from diagrams.scenario import ROBOT_ALIASES, ROBOTS, load_scenario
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
                 contour_start: str = "ray", overrides=()) -> np.ndarray:
    settings = [f"contour_start={contour_start}"]
    if tracking is not None:
        settings.append(f"sensor.tracking={tracking}")
    if tilted:
        settings += [f"camera.{key}={list(value)}"
                     for key, value in zip(("position", "target", "up"), TILTED[name],
                                           strict=True)]
    scenario = load_scenario(name, [*(Override.set(text) for text in settings), *overrides],
                             robot=robot, sensor="rendered")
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
                                     description=description(__doc__))
    parser.add_argument("--poses", type=count(1), default=12,
                        help="seeded poses per object and camera (default: 12)")
    parser.add_argument("--robot", choices=sorted([*ROBOTS, *ROBOT_ALIASES]), default=None,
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
    parser.add_argument("--json", type=path_text, default=None, metavar="FILE",
                        help="also write the rows as JSON (default: none)")
    add_scenario_arguments(parser)
    args = parser.parse_args(argv)
    try:
        if args.json is not None:
            writable_file(args.json, "--json")
        overrides = scenario_overrides(args)
        # every flag checked before anything is simulated
        scenarios = [load_scenario(name, overrides, sensor="rendered") for name in args.objects]
    except ValueError as error:
        parser.error(str(error).splitlines()[0])
    if args.check:
        for scenario in scenarios:
            print_check(scenario, [override.origin for override in overrides])
        return 0
    print(f"{'object':8} {'camera':16} {'mean px':>8} {'median':>8} {'max':>8} {'lost':>5}")
    rows = []
    for name in args.objects:
        for tilted in (False, True):
            robot = args.robot or (None if name.endswith("_marker") else "gantry")
            e = point_errors(name, tilted, args.poses, robot=robot, tracking=args.tracking,
                             contour_start=args.contour_start, overrides=overrides)
            lost = int(np.isnan(e).sum() / 50)
            e = e[np.isfinite(e)]
            camera = "tilted and rolled" if tilted else "top-down"
            rows.append({"object": name, "camera": camera, "robot": robot or "scenario's",
                         "mean_px": float(e.mean()), "median_px": float(np.median(e)),
                         "max_px": float(e.max()), "lost_frames": lost})
            print(f"{name:8} {camera:16} {e.mean():8.3f} {np.median(e):8.3f} {e.max():8.3f} "
                  f"{lost:5d}")
    if args.json is not None:
        write_json_atomically(args.json, {
            "rows": rows, "poses": args.poses, "tracking": args.tracking or "scenario's",
            "contour_start": args.contour_start})
    return 0


def render(numbers: dict) -> list[tuple[str, str]]:
    """The docs' table of a ``--json`` file (``benchmarks.tables``)."""
    return [("table", table(["object", "robot", "camera", "mean px", "median px", "max px"],
                            [[row["object"], row["robot"], row["camera"],
                              f"{row['mean_px']:.2f}", f"{row['median_px']:.2f}",
                              f"{row['max_px']:.2f}"] for row in numbers["rows"]])),
            ("setup", f"{numbers['poses']} seeded poses per row, 640 x 480, per-point "
                      f"error; tracking: {numbers['tracking']}; closed contours start by the "
                      f"{numbers['contour_start']} rule.")]


if __name__ == "__main__":
    sys.exit(main())
