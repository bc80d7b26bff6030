"""Closed-loop sweep over seeded random targets: convergence and iteration counts.

    python -m benchmarks.target_sweep --scenario box --targets 10 --method pca-inverse

Target offsets are drawn uniformly in [-max_translation, max_translation]^2 x
[-max_rotation, max_rotation] from ``--seed``; target j uses servo seed j. The scenario
is loaded once, with the flags, ``--scenario-text`` and ``--set`` laid over it, and
validated there. Prints one row per target and the median / max iterations;
``--output`` also writes the rows and the summary as JSON.
"""

import contextlib
import sys

import numpy as np

from benchmarks.cluster import (
    add_cluster_arguments,
    run_cases,
    run_job,
    scenario_job,
    sweep_cluster,
)
from diagrams.cli import (
    MAX_SEED,
    OneLineErrorParser,
    add_scenario_arguments,
    count,
    description,
    finite,
    path_text,
    print_check,
    scenario_overrides,
    show_progress,
    writable_file,
)
from diagrams.results import write_json_atomically
from diagrams.scenario import (
    ROBOT_ALIASES,
    ROBOTS,
    SENSORS,
    builtin_scenarios,
    resolve_scenario,
)
from diagrams.sensors import TRACKINGS
from systems.servo_config import SERVO_METHODS, STEP_POLICIES

ROW_KEYS = ("seed", "target_offset", "converged", "status", "iterations", "final_ase",
            "final_pose_error", "motion_limited_iterations", "wall_time_s",
            "simulated_time_s", "final_max_sample_error_px", "final_shape_error_mm")


def sweep_offsets(count: int, seed: int, max_translation: float,
                  max_rotation: float, dimension: int = 3) -> np.ndarray:
    """``count`` seeded target offsets, uniform within the bounds per axis: planar (dx,
    dy, dtheta) or, ``dimension`` 6, spatial (dx, dy, dz, droll, dpitch, dyaw)."""
    rng = np.random.default_rng(seed)
    translations, rotations = (2, 1) if dimension == 3 else (3, 3)
    bounds = np.array([max_translation] * translations + [max_rotation] * rotations)
    return rng.uniform(-1.0, 1.0, size=(count, dimension)) * bounds


def pose_error_sizes(error) -> tuple[float, float]:
    """(position m, rotation rad) of a final pose error: planar (dx, dy, dtheta) the x-y
    distance and |dtheta|; spatial the norms of its translation and rotation vector."""
    error = np.asarray(error, dtype=float)
    if error.size == 6:
        return float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))
    return float(np.hypot(error[0], error[1])), float(abs(error[2]))


def sweep_row(job: dict) -> dict:
    """One target's row (in a worker): the run of ``scenario_job`` ``job``, summarised; a
    target the scenario refuses (outside the workspace, not visible) is an ``invalid``
    row, not a crash."""
    try:
        result = run_job(job)
    except ValueError as error:
        return failed_row(job["seed"], job["target_offset"], "invalid", str(error))
    row = {key: result[key] for key in ROW_KEYS}
    row["final_depth_error_mm"] = result.get("final_depth_error_mm")  # RGB-D runs only
    row["occlusion"] = result.get("occlusion")  # with an occluder only
    if row["final_ase"] is None:  # no usable frame (lost): a number in the tables
        row["final_ase"] = float("nan")
    ase = np.array([np.nan if a is None else a for a in result["ase"]], dtype=float)
    row["max_ase"] = float(np.nanmax(ase)) if np.isfinite(ase).any() else None
    row["initial_ase"] = float(ase[0])
    row["servo_wall_time_s"], row["frames"] = result["servo_wall_time_s"], len(result["ase"])
    return row


def failed_row(seed: int, offset, status: str, error: str) -> dict:
    """A case that did not run (``invalid`` target, or ``error``: its worker failed)."""
    return {"seed": seed, "target_offset": list(offset), "converged": False,
            "status": status, "iterations": 0, "final_ase": float("nan"),
            "final_pose_error": [float("nan")] * len(offset), "motion_limited_iterations": 0,
            "wall_time_s": 0.0, "simulated_time_s": 0.0, "max_ase": float("nan"),
            "initial_ase": float("nan"), "servo_wall_time_s": 0.0, "frames": 0,
            "final_max_sample_error_px": None, "final_shape_error_mm": None,
            "final_depth_error_mm": None, "error": error}


def run_sweep(scenario, offsets, progress: bool = False) -> list[dict]:
    """Rows of ``sweep_row``, one per target offset (target j with servo seed j), on the
    sweep's Dask cluster (``benchmarks.cluster``: the enclosing ``sweep_cluster``, else a
    LocalCluster for this call), in order."""
    jobs = [scenario_job(scenario, j, offset) for j, offset in enumerate(offsets)]
    rows = run_cases(sweep_row, jobs, progress, desc="targets")
    return [failed_row(job["seed"], job["target_offset"], "error", row["error"])
            if row.get("worker_failed") else row
            for job, row in zip(jobs, rows, strict=True)]


def successful(rows: list[dict]) -> list[dict]:
    """The rows that succeeded: converged with final ASE < 1 px."""
    return [row for row in rows if row["converged"] and row["final_ase"] < 1.0]


def status_counts(rows: list[dict]) -> dict:
    """How many rows ended in each status."""
    return {status: sum(row["status"] == status for row in rows)
            for status in sorted({row["status"] for row in rows})}


def summarize(rows: list[dict]) -> dict:
    """Success rate (terminated with final ASE < 1 px), median and 90th-percentile
    iterations of the successful runs, median wall time per run, and the successes' median
    and largest true shape error (mm; None where the plant cannot know it)."""
    success = successful(rows)
    iterations = np.array([row["iterations"] for row in success], dtype=float)
    shapes = [row["final_shape_error_mm"]["max"] for row in success
              if row.get("final_shape_error_mm") is not None]
    return {"runs": len(rows), "successes": len(success),
            "success_rate": len(success) / len(rows) if rows else float("nan"),
            "median_iterations": float(np.median(iterations)) if success else float("nan"),
            "p90_iterations": float(np.percentile(iterations, 90)) if success else float("nan"),
            "median_wall_s": float(np.median([row["wall_time_s"] for row in rows])),
            # The true shape error (max over the object's points, mm) of the successes.
            "median_shape_error_mm": float(np.median(shapes)) if shapes else None,
            "max_shape_error_mm": float(np.max(shapes)) if shapes else None}


def _parser() -> OneLineErrorParser:
    parser = OneLineErrorParser(prog="python -m benchmarks.target_sweep",
                                description=description(__doc__))
    parser.add_argument("--scenario", default="box",
                        help=f"built-in scenario {builtin_scenarios()} or a YAML file "
                             "(default: box)")
    parser.add_argument("--robot", choices=sorted([*ROBOTS, *ROBOT_ALIASES]), default=None,
                        help="gantry or arm (default: the scenario's)")
    parser.add_argument("--sensor", choices=sorted(SENSORS), default=None,
                        help="projected or rendered (default: the scenario's)")
    parser.add_argument("--gain", type=finite, default=None,
                        help="alpha (default: the scenario's)")
    parser.add_argument("--method", default="pca-inverse", choices=sorted(SERVO_METHODS),
                        help="servo method (default: pca-inverse)")
    parser.add_argument("--targets", type=count(1), default=10,
                        help="number of seeded targets (default: 10)")
    parser.add_argument("--seed", type=count(0, MAX_SEED), default=2026,
                        help="seed of the target draw (default: 2026)")
    parser.add_argument("--max-translation", type=finite, default=0.08,
                        help="largest target translation per axis, metres (default: 0.08)")
    parser.add_argument("--max-rotation", type=finite, default=0.35,
                        help="largest target rotation, radians (default: 0.35)")
    parser.add_argument("--contour-noise", type=finite, default=None, metavar="PX",
                        help="white Gaussian noise on every contour coordinate, px (seeded "
                             "by the target's seed; default: the scenario's)")
    parser.add_argument("--tracking", choices=TRACKINGS, default=None,
                        help="rendered sensor: end-effector pixel from the projection "
                             "(ideal) or the detected marker (default: the scenario's)")
    parser.add_argument("--estimator-pose", choices=("commanded", "measured"), default=None,
                        help="poses in the estimator's window: commanded (the paper) or the "
                             "gripper's measured pose (default: the scenario's)")
    parser.add_argument("--step-policy", choices=STEP_POLICIES, default=None,
                        help="constant (the paper's alpha) or adaptive (default: the "
                             "scenario's)")
    parser.add_argument("--max-iterations", type=count(1), default=None,
                        help="cap per run (default: the scenario's)")
    add_cluster_arguments(parser)
    parser.add_argument("--output", type=path_text, default=None, metavar="FILE",
                        help="also write the rows and the summary as JSON (default: none)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_scenario_arguments(parser)
    return parser


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.output is not None:
            writable_file(args.output, "--output")
        if args.contour_noise is not None and args.contour_noise < 0:
            raise ValueError(f"--contour-noise must be >= 0 px, got {args.contour_noise}")
        scenario, applied = resolve_scenario(args.scenario, scenario_overrides(args),
                                             robot=args.robot, sensor=args.sensor)
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error).splitlines()[0])
    if args.check:
        print_check(scenario, applied)
        print(f"# {args.targets} targets: each run costs at most the above")
        return 0
    offsets = sweep_offsets(args.targets, args.seed, args.max_translation, args.max_rotation,
                            scenario.servo.motion_dimension)
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(sweep_cluster(args.workers, args.scheduler))
        except ValueError as error:
            parser.error(str(error))
        rows = run_sweep(scenario, offsets, progress=show_progress(args.quiet))
    names = ("dx", "dy", "dz", "droll", "dpitch", "dyaw") if len(offsets[0]) == 6 else \
        ("dx", "dy", "dth")
    print(f"{'seed':>4} " + " ".join(f"{name:>7}" for name in names) +
          f" {'ASE_0':>6} {'status':>19} {'iters':>6} {'final ASE':>9} {'pos mm':>8} "
          f"{'rot mrad':>8} {'limited':>7} {'wall s':>6}")
    for row in rows:
        position, rotation = pose_error_sizes(row["final_pose_error"])
        print(f"{row['seed']:>4} " + " ".join(f"{value:7.3f}" for value in row["target_offset"]) +
              f" {row['initial_ase']:6.2f} {row['status']:>19} "
              f"{row['iterations']:6d} {row['final_ase']:9.3f} {1e3 * position:8.2f} "
              f"{1e3 * rotation:8.2f} {row['motion_limited_iterations']:7d} "
              f"{row['wall_time_s']:6.1f}")
    for row in rows:
        if "error" in row:
            print(f"seed {row['seed']}: {row['error']}")
    iterations = np.array([row["iterations"] for row in rows if row["status"] != "invalid"])
    converged = np.array([row["converged"] and row["final_ase"] < 1.0 for row in rows])
    median = f"{np.median(iterations):.0f}, max {iterations.max()}" if iterations.size else \
        "none (every target invalid)"
    print(f"{scenario.name}/{scenario.robot.kind}/{scenario.method}: {converged.sum()}/"
          f"{len(rows)} converged with final ASE < 1 px; iterations median {median}")
    if args.output:
        write_json_atomically(args.output, {"rows": rows, "summary": summarize(rows)})
    return 0 if converged.all() else 1


if __name__ == "__main__":
    sys.exit(main())
