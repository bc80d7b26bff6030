"""Run one contour-servoing scenario end to end and write its results.

    python -m diagrams.simulate --scenario cable --seed 0 \
        --target-offset -0.08 0.04 0.5 --output out/cable

The target is produced as in the paper's experiments: the robot moves by the
target offset (metres, metres, radians, in the table plane), the contour is
recorded once the object has settled, the robot starts again from the initial
pose, and the servo runs until its termination condition (or a cap).

Writes ``DIR/result.json`` and ``DIR/ase.png`` (ASE per iteration, blue before
termination, red after, dashed line at the threshold, as the paper's figures).
"""

import os
import signal
import sys


def _quit_while_loading(signum, frame):
    """A signal while the modules below load: one line, exit 128 + the signal, no
    traceback (nothing has run, nothing is written)."""
    del frame
    name = "Ctrl-C" if signum == signal.SIGINT else signal.Signals(signum).name
    os.write(2, f"python -m diagrams.simulate: interrupted ({name}) while loading; nothing "
                f"written\n".encode())
    os._exit(128 + signum)


if __name__ == "__main__":
    for _signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(_signum, _quit_while_loading)

import argparse
import json
import logging
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams

from diagrams.cli import (
    MAX_SEED,
    OneLineErrorParser,
    add_scenario_arguments,
    count,
    finite,
    path_text,
    print_check,
    scenario_overrides,
    show_progress,
)
from diagrams.outputs import RunOutputs, interrupt_reason, interrupts
from diagrams.results import summary_line
from diagrams.run import RunInterrupted, run
from diagrams.scenario import (
    ROBOT_ALIASES,
    ROBOTS,
    SENSORS,
    builtin_scenarios,
    resolve_scenario,
)
from diagrams.sensors import TRACKINGS
from diagrams.station import target_pose_problem
from systems.fault_injector import FAULT_HELP, Fault
from systems.servo_config import CONTOURS, SERVO_METHODS, STEP_POLICIES, TERMINATIONS


def _read_target_contour(path: Path, servo) -> np.ndarray:
    """The target contour of ``--target-contour``: 2K pixel coordinates, or for an RGB-D
    servo 3K numbers (the 2K pixels, then each sample's depth x ``servo.depth_weight``,
    as the station's contour output gives them)."""
    size, K = servo.contour_size, servo.num_samples
    layout = f"2K = {size} pixel coordinates [u1, v1, ..., uK, vK]" if not servo.rgbd else \
        (f"3K = {size} numbers (an RGB-D contour: [u1, v1, ..., uK, vK], then the K depths "
         f"x servo.depth_weight, as the station's contour gives them)")
    try:
        if not path.is_file():
            raise ValueError("not a file" if path.exists() else "no such file")
        if path.stat().st_size > 64 * size + 1024:  # as many numbers as JSON
            raise ValueError(f"{path.stat().st_size} bytes is more than {size} numbers take")
        contour = np.asarray(json.loads(path.read_text()), dtype=float)
    except (OSError, ValueError, TypeError) as error:
        raise ValueError(f"--target-contour {path}: {' '.join(str(error).split())}") from None
    if contour.shape != (size,) or not np.all(np.isfinite(contour)):
        found = f"{contour.size} numbers" if contour.ndim == 1 else f"shape {contour.shape}"
        raise ValueError(f"--target-contour {path} must hold a list of {layout}, finite "
                         f"(K = {K}); it holds {found}")
    return contour


def _fault(text: str) -> Fault:
    try:
        return Fault.parse(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--fault ")) from None


def _parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="python -m diagrams.simulate",
        description="Contour servoing of a held object to a target contour (Drake simulation).")
    parser.add_argument("--scenario", default="cable",
                        help=f"built-in scenario name {builtin_scenarios()} or a YAML file "
                             "(default: cable)")
    parser.add_argument("--robot", choices=sorted([*ROBOTS, *ROBOT_ALIASES]), default=None,
                        help="robot holding the object: the fast planar gantry or the KUKA "
                             "LWR IV / iiwa14 arm (lwr: its old name; default: the scenario's)")
    parser.add_argument("--sensor", choices=sorted(SENSORS), default=None,
                        help="contour source: exact projection, or rendered image + contour "
                             "extraction (default: the scenario's)")
    parser.add_argument("--gain", type=finite, default=None, metavar="ALPHA",
                        help="control gain alpha (default: the scenario's, paper 0.01; "
                             "--sensor rendered on a projected scenario brings 0.1, since "
                             "with image noise 0.05-0.1 is needed, see docs/vision.md)")
    parser.add_argument("--contour-noise", type=finite, default=None, metavar="PX",
                        help="std (pixels) of white Gaussian noise added to every contour "
                             "coordinate each frame, seeded by --seed (default: the "
                             "scenario's, 0)")
    parser.add_argument("--excitation", type=finite, default=None, metavar="FRACTION",
                        help="persistent excitation (not in the paper): a seeded random "
                             "motion of up to FRACTION x the initial amplitudes added to "
                             "every servo motion (default: the scenario's, 0)")
    parser.add_argument("--estimator-pose", choices=("commanded", "measured"), default=None,
                        help="poses the interaction-matrix estimator pairs with the contours: "
                             "commanded (the paper: r + dr) or the gripper's measured pose "
                             "(default: the scenario's, commanded)")
    parser.add_argument("--tracking", choices=TRACKINGS, default=None,
                        help="rendered sensor: the end-effector pixel from the grasp point's "
                             "projection (ideal) or the green marker found in the image "
                             "(the gantry, or the arm with an L-shaped tool: box_marker, "
                             "cable_marker; default: the scenario's)")
    parser.add_argument("--method", default=None, choices=sorted(SERVO_METHODS),
                        help="servo variant (default: the scenario's, pca-inverse): "
                             "pca-inverse (eq. one-step-ctrl-inv), pca-direct (eq. "
                             "one-step-ctrl), pca-broyden (PCA features, the paper's Broyden "
                             "update of the direct matrix, beta = servo.broyden_gain), and the "
                             "paper's baselines fourier (first-order Fourier coefficients) and "
                             "moments (image moments, analytic matrix; closed contours only)")
    parser.add_argument("--seed", type=count(0, MAX_SEED), default=0,
                        help="seed of the initial random motions (default: 0)")
    parser.add_argument("--target-offset", type=finite, nargs="+", default=None,
                        metavar="D",
                        help="target = initial pose moved by the offset: DX DY DTHETA (m, m, "
                             "rad) for a planar scenario, DX DY DZ DROLL DPITCH DYAW for a "
                             "spatial one (servo.motion_dimension 6: plate_6dof) (default: "
                             "the scenario's target_offset)")
    parser.add_argument("--target-contour", type=Path, default=None, metavar="FILE.json",
                        help="the target contour, a JSON list of 2K pixel coordinates "
                             "[u1, v1, ..., uK, vK] (RGB-D: 3K, the K depths x "
                             "servo.depth_weight after them), instead of recording it at the "
                             "target offset (needed with a real arm, driver: !Lcm; the offset then "
                             "only serves the reported pose error)")
    parser.add_argument("--max-iterations", type=count(1), default=None,
                        help="cap on servo iterations (default: the scenario's)")
    parser.add_argument("--output", type=path_text, required=True,
                        help="directory for result.json and ase.png")
    parser.add_argument("--meshcat", action="store_true",
                        help="serve the scene live in Meshcat (prints the URL; runs in real "
                             "time; waits for Enter at the end)")
    parser.add_argument("--record", type=path_text, default=None, metavar="FILE.html",
                        help="save a self-contained Meshcat replay of the run to FILE.html")
    parser.add_argument("--debug-frames", type=path_text, default=None, metavar="DIR",
                        help="save every 10th iteration's camera view with the current "
                             "(yellow) and target (red) contours to DIR/frame_*.png")
    parser.add_argument("--contour", choices=CONTOURS, default=None,
                        help="the servo's contour: 2d (u, v per sample, the paper) or rgbd "
                             "(and the depth at each sample, weighted by servo.depth_weight "
                             "px/m; a plate, a PCA method) (default: the scenario's, 2d)")
    parser.add_argument("--step-policy", choices=STEP_POLICIES, default=None,
                        help="constant: the paper's alpha every step; adaptive (beyond the "
                             "paper): alpha grows while the steps deliver what L_hat "
                             "promised, shrinks when not, in [alpha, 1], never so small "
                             "that a step drowns in the contour noise (default: the "
                             "scenario's, adaptive)")
    parser.add_argument("--termination", choices=TERMINATIONS, default=None,
                        help="robust (default): the paper's rule on a median of 3 ASE, "
                             "confirmed, behind a gate that withholds repeated and outlier "
                             "frames; paper: the paper's rule on every frame (default: the "
                             "scenario's)")
    parser.add_argument("--recoveries", type=count(0), default=None, metavar="N",
                        help="re-excitations (a burst of M random motions) after a stall "
                             "before the run ends stalled; the paper's loop: "
                             "--termination paper --recoveries 0 (default: the scenario's, 2)")
    parser.add_argument("--fault", type=_fault, action="append", default=[],
                        metavar="KIND:ARG",
                        help="inject a camera fault between sensor and servo (repeatable, "
                             f"seeded by --seed): {FAULT_HELP}; FRAME counts sampling "
                             "instants from 0 (docs/user-guide.md, Faults)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_scenario_arguments(parser)
    return parser


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    outputs: list[RunOutputs] = []  # once made: its results are written or not
    try:
        with interrupts():  # the first SIGINT, SIGTERM or SIGHUP from here on: one line
            return _checked_run(parser, args, outputs)
    except KeyboardInterrupt as stop:  # outside the servo's run (it writes its own)
        written = bool(outputs) and outputs[0].committed
        parser.exit(128 + getattr(stop, "signum", 2),
                    f"{parser.prog}: interrupted ({interrupt_reason(stop)}) " +
                    (f"after the results were written to {args.output}\n" if written else
                     "before the servo started; nothing written\n"))


def _checked_run(parser, args, outputs: list) -> int:
    """``main`` once its flags are parsed: the scenario and the output folder checked
    (``--check`` stops there and creates nothing), then the run."""
    try:
        scenario, applied = resolve_scenario(args.scenario, scenario_overrides(args),
                                             robot=args.robot, sensor=args.sensor)
        target_contour = None if args.target_contour is None else \
            _read_target_contour(args.target_contour, scenario.servo)
        _check_target(scenario, target_contour)
        outputs.append(RunOutputs(args.output, args.record, args.debug_frames,
                                  create=not args.check))
    except (FileNotFoundError, ValueError, RuntimeError) as error:
        parser.error(str(error).splitlines()[0])
    if args.check:
        print_check(scenario, applied)
        return 0
    try:
        with outputs[0]:
            return _simulate(parser, args, scenario, applied, target_contour, outputs[0])
    except ValueError as error:  # the lock, or an unwritable result: one line
        parser.exit(1 if str(error).startswith("cannot write") else 2,
                    f"{parser.prog}: error: {str(error).splitlines()[0]}\n")


def _check_target(scenario, target_contour) -> None:
    """A target pose the robot cannot be sent to (outside the workspace or the object's
    reach, the object in the table) refused before any output exists (ValueError)."""
    offset = np.asarray(scenario.target_offset, dtype=float)
    space = scenario.servo.pose_space
    if target_contour is not None or scenario.driver.kind != "simulated" or \
            offset.shape != (space.dimension,) or not np.all(np.isfinite(offset)):
        return  # given, a real arm's, or malformed (the run says how)
    problem = target_pose_problem(scenario, scenario.target_pose(offset))
    if problem:
        raise ValueError(problem)


def _simulate(parser, args, scenario, applied, target_contour, outputs: RunOutputs) -> int:
    """The run of ``main``, its outputs locked and its signals raised as interrupts."""
    for origin in applied:
        if "(implied by" in origin:
            print(f"note: {origin}", flush=True)
    meshcat = None
    if args.meshcat or args.record:
        # Only recording: no URL (Drake logs one at INFO) that would die with the run.
        drake_log = logging.getLogger("drake")
        level = drake_log.level
        if not args.meshcat:
            drake_log.setLevel(logging.WARNING)
        meshcat = Meshcat(MeshcatParams(host="localhost", port=None if args.meshcat else 0))
        drake_log.setLevel(level)
        if args.meshcat:
            print(f"Meshcat: {meshcat.web_url()}", flush=True)
    try:
        # Live: watched in Meshcat, or a real arm (its time is the wall clock's).
        live = args.meshcat or scenario.driver.kind != "simulated"
        result = run(scenario, args.seed, scenario.target_offset, target_contour=target_contour,
                     progress=show_progress(args.quiet), meshcat=meshcat, record=args.record,
                     realtime_rate=1.0 if live else 0.0, debug_frames=outputs.staged_frames,
                     faults=args.fault)
    except ValueError as error:  # an unreachable or invisible target, an impossible pose
        parser.error(str(error).splitlines()[0])
    except RuntimeError as error:  # Drake refused to build or start the simulation
        parser.exit(1, f"{parser.prog}: error: {' '.join(str(error).split())}\n")
    except RunInterrupted as stop:  # the result so far is written, then one line
        stop.result["overrides"] = applied
        outputs.commit(stop.result)
        code = 128 + getattr(stop.cause, "signum", 2) \
            if stop.result["status"] == "interrupted" else 1
        parser.exit(code, f"{parser.prog}: {stop.result['error']} at iteration "
                          f"{len(stop.result['ase'])}; partial result in {args.output}\n")
    result["overrides"] = applied
    outputs.commit(result)
    print(summary_line(result, args.output))
    if args.record:
        print(f"replay saved to {args.record}")
    if args.meshcat and sys.stdin.isatty():
        try:
            input("Press Enter to close Meshcat.")
        except (EOFError, KeyboardInterrupt):
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
