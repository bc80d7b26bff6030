"""Closed-loop sweep over seeded random targets: convergence and iteration counts.

    python -m benchmarks.target_sweep --scenario box --targets 10 --method pca-inverse

Target offsets are drawn uniformly in [-max_translation, max_translation]^2 x
[-max_rotation, max_rotation] from ``--seed``; target j uses servo seed j.
Prints one row per target and the median / max iterations; ``--output`` also
writes the rows as JSON.
"""

import contextlib
import sys

import numpy as np

from benchmarks.cluster import add_cluster_arguments, run_cases, sweep_cluster
from diagrams.cli import OneLineErrorParser, count, finite, path_text, writable_file
from diagrams.results import write_json_atomically
from diagrams.run import run
from diagrams.scenario import ROBOTS, SENSORS, load_scenario
from diagrams.sensors import TRACKINGS
from systems.servo_config import SERVO_METHODS, STEP_POLICIES


def sweep_offsets(count: int, seed: int, max_translation: float,
                  max_rotation: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    bounds = np.array([max_translation, max_translation, max_rotation])
    return rng.uniform(-1.0, 1.0, size=(count, 3)) * bounds


def _run(job):
    scenario_name, robot, sensor, gain, method, seed, offset, *options = job
    try:
        scenario = load_scenario(scenario_name, robot=robot, sensor=sensor, method=method)
        for name, value in (options[0] if options else {}).items():
            if name == "servo":  # servo parameters: {"termination": "paper", ...}
                for key, item in value.items():
                    setattr(scenario.servo, key, item)
                continue
            if name == "tracking" and scenario.sensor.kind != "rendered":
                raise ValueError("tracking needs the rendered sensor")
            setattr(scenario.sensor if name == "tracking" else scenario, name, value)
        if gain is not None:
            scenario.servo.gain = gain
        result = run(scenario, seed, offset)
    except ValueError as error:  # e.g. a target outside the workspace: a row, not a crash
        return failed_row(seed, offset, "invalid", str(error))
    keys = ("seed", "target_offset", "converged", "status", "iterations", "final_ase",
            "final_pose_error", "motion_limited_iterations", "wall_time_s", "simulated_time_s")
    row = {key: result[key] for key in keys}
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
            "final_pose_error": [float("nan")] * 3, "motion_limited_iterations": 0,
            "wall_time_s": 0.0, "simulated_time_s": 0.0, "max_ase": float("nan"),
            "initial_ase": float("nan"), "servo_wall_time_s": 0.0, "frames": 0,
            "error": error}


def run_sweep(jobs: list, progress: bool = False) -> list[dict]:
    """Rows of ``_run`` for jobs (scenario, robot, sensor, gain, method, seed, offset[,
    options]) on the sweep's Dask cluster (``benchmarks.cluster``: the enclosing
    ``sweep_cluster``, else a LocalCluster for this call), in order."""
    rows = run_cases(_run, jobs, progress, desc="targets")
    return [failed_row(job[5], job[6], "error", row["error"])
            if row.get("status") == "error" and "seed" not in row else row
            for job, row in zip(jobs, rows, strict=True)]


def summarize(rows: list[dict]) -> dict:
    """Success rate (terminated with final ASE < 1 px), median and 90th-percentile
    iterations of the successful runs, median wall time per run."""
    success = [row for row in rows if row["converged"] and row["final_ase"] < 1.0]
    iterations = np.array([row["iterations"] for row in success], dtype=float)
    return {"runs": len(rows), "successes": len(success),
            "success_rate": len(success) / len(rows) if rows else float("nan"),
            "median_iterations": float(np.median(iterations)) if success else float("nan"),
            "p90_iterations": float(np.percentile(iterations, 90)) if success else float("nan"),
            "median_wall_s": float(np.median([row["wall_time_s"] for row in rows]))}


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.target_sweep",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="box")
    parser.add_argument("--robot", choices=sorted(ROBOTS), default=None)
    parser.add_argument("--sensor", choices=sorted(SENSORS), default=None)
    parser.add_argument("--gain", type=finite, default=None, help="override alpha")
    parser.add_argument("--method", default="pca-inverse", choices=sorted(SERVO_METHODS))
    parser.add_argument("--targets", type=count(1), default=10)
    parser.add_argument("--seed", type=count(0), default=2026, help="seed of the target draw")
    parser.add_argument("--max-translation", type=finite, default=0.08, help="metres")
    parser.add_argument("--max-rotation", type=finite, default=0.35, help="radians")
    parser.add_argument("--contour-noise", type=finite, default=None, metavar="PX",
                        help="white Gaussian noise on every contour coordinate, px (seeded "
                             "by the target's seed; default: the scenario's)")
    parser.add_argument("--tracking", choices=TRACKINGS, default=None,
                        help="rendered sensor: end-effector pixel from the projection "
                             "(ideal) or the detected marker (gantry)")
    parser.add_argument("--estimator-pose", choices=("commanded", "measured"), default=None,
                        help="poses in the estimator's window: commanded (the paper) or the "
                             "gripper's measured pose (default: the scenario's, commanded)")
    parser.add_argument("--step-policy", choices=STEP_POLICIES, default=None,
                        help="constant (the paper's alpha) or adaptive (default: the "
                             "scenario's)")
    parser.add_argument("--max-iterations", type=count(1), default=None,
                        help="cap per run (default: the scenario's)")
    add_cluster_arguments(parser)
    parser.add_argument("--output", type=path_text, default=None, metavar="FILE",
                        help="also write the rows and the summary as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        if args.output is not None:
            writable_file(args.output, "--output")
        if args.contour_noise is not None and args.contour_noise < 0:
            raise ValueError(f"--contour-noise must be >= 0 px, got {args.contour_noise}")
    except ValueError as error:
        parser.error(str(error))
    offsets = sweep_offsets(args.targets, args.seed, args.max_translation, args.max_rotation)
    options = {name: value for name, value in (("tracking", args.tracking),
                                               ("estimator_pose", args.estimator_pose),
                                               ("max_iterations", args.max_iterations),
                                               ("contour_noise_px", args.contour_noise))
               if value is not None}
    if args.step_policy is not None:
        options["servo"] = {"step_policy": args.step_policy}
    jobs = [(args.scenario, args.robot, args.sensor, args.gain, args.method, j, offset,
             options) for j, offset in enumerate(offsets)]
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(sweep_cluster(args.workers, args.scheduler))
        except ValueError as error:
            parser.error(str(error))
        rows = run_sweep(jobs, progress=not args.quiet)
    print(f"{'seed':>4} {'dx':>7} {'dy':>7} {'dth':>7} {'ASE_0':>6} {'status':>15} {'iters':>6} "
          f"{'final ASE':>9} {'|dxy| mm':>8} {'dth mrad':>8} {'limited':>7} {'wall s':>6}")
    for row in rows:
        dx, dy, dth = row["target_offset"]
        ex, ey, eth = row["final_pose_error"]
        print(f"{row['seed']:>4} {dx:7.3f} {dy:7.3f} {dth:7.3f} {row['initial_ase']:6.2f} "
              f"{row['status']:>15} "
              f"{row['iterations']:6d} {row['final_ase']:9.3f} {1e3 * np.hypot(ex, ey):8.2f} "
              f"{1e3 * abs(eth):8.2f} {row['motion_limited_iterations']:7d} "
              f"{row['wall_time_s']:6.1f}")
    for row in rows:
        if "error" in row:
            print(f"seed {row['seed']}: {row['error']}")
    iterations = np.array([row["iterations"] for row in rows if row["status"] != "invalid"])
    converged = np.array([row["converged"] and row["final_ase"] < 1.0 for row in rows])
    robot = args.robot or load_scenario(args.scenario).robot.kind
    print(f"{args.scenario}/{robot}/{args.method}: {converged.sum()}/{len(rows)} converged "
          f"with final ASE < 1 px; iterations median {np.median(iterations):.0f}, "
          f"max {iterations.max()}")
    if args.output:
        write_json_atomically(args.output, {"rows": rows, "summary": summarize(rows)})
    return 0 if converged.all() else 1


if __name__ == "__main__":
    sys.exit(main())
