"""The closed loop and the one run loop.

    closed loop = station (robot + object + camera) + servo subdiagram + target contour

``build_closed_loop`` wires it; Drake logs the ASE, the status, the commands and
the measured poses at every sampling instant (``LogVectorOutput``); the servo
decides termination and stall in its own Context, and ``run`` ends the simulation
through ``Simulator.set_monitor`` (``EventStatus.ReachedTermination``). ``run``
serves the script, the benchmarks, the reproduction, the notebooks and the tests.

Timing: the servo samples at t_i = i * period and decides at t_i + latency; the
loggers publish at t_i, before that instant's samples, so the entry logged at
t_{i+1} is iteration i's decision (and the pose the robot reached for it).
"""

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, VectorLogSink
from tqdm import tqdm

from diagrams.lcm_guard import REASONS
from diagrams.outputs import interrupt_reason
from diagrams.results import save_debug_frame, summarize, write_atomically
from diagrams.scenario import Scenario, scenario_as_dict
from diagrams.servo import make_servo_diagram
from diagrams.station import Station, make_station, record_target, seeded_context
from diagrams.visualization import show_target_contour
from systems.contour_depth import curve_depths, plane_depths, rgbd_contour
from systems.fault_injector import FaultInjector
from systems.frame_gate import FrameVerdict
from systems.gripper_pose import pose_to_transform
from systems.pose_space import SPATIAL
from systems.servo_controller import ServoController, ServoStatus

#: The servo's outputs the closed loop exports.
SERVO_OUTPUTS = ("pose_command", "status", "ase", "max_sample_error", "depth_error",
                 "tracking_lag", "feature", "local_target", "frame_counts")
#: What the loggers record at every sampling instant: (source, port).
LOGGED = {"ase": "servo", "max_sample_error": "servo", "depth_error": "servo",
          "tracking_lag": "servo", "status": "servo", "pose_command": "servo",
          "gripper_pose": "station"}


class RunInterrupted(Exception):
    """The run stopped before its end (Ctrl-C or an error inside the simulation);
    ``result`` is the result so far, with status ``interrupted`` or ``error``."""

    def __init__(self, result: dict, cause: BaseException):
        super().__init__(result["error"])
        self.result, self.cause = result, cause


@dataclass
class ClosedLoop:
    scenario: Scenario
    station: Station
    servo: Diagram
    diagram: Diagram
    target_contour: np.ndarray
    loggers: dict[str, VectorLogSink]
    seed: int
    companions: tuple = ()
    target_outline: np.ndarray | None = None  # the object's outline at the target (px)

    @property
    def controller(self) -> ServoController:
        return self.servo.GetSubsystemByName("servo_controller")

    def create_context(self):
        """Robot at rest at the initial pose, object as it starts, random sources
        (contour noise) seeded with the loop's seed; the sensor told the target's outline
        where it fills hidden stretches from it."""
        context = seeded_context(self.diagram, self.seed, (self.station, *self.companions))
        if self.target_outline is not None:
            extractor = self.station.diagram.GetSubsystemByName("contour_extractor")
            extractor.set_target_outline(extractor.GetMyMutableContextFromRoot(context),
                                         self.target_outline, self.target_contour)
        return context

    def log(self, name: str, root_context) -> np.ndarray:
        """Everything logged of ``name`` so far, one row per sampling instant from t = 0."""
        logger = self.loggers[name]
        return logger.FindLog(root_context).data().T.copy()


def build_closed_loop(scenario: Scenario, target_contour: np.ndarray, seed: int = 0,
                      meshcat: Meshcat | None = None, log=tuple(LOGGED),
                      companions=(), faults=(), target_pose=None,
                      target_points=None, target_outline=None) -> ClosedLoop:
    """Station + servo + constant target contour; exports the station's outputs and the
    servo's ``SERVO_OUTPUTS``; logs ``log`` (names of ``LOGGED``, or ``contour``) every
    servo period. ``companions``: parts simulated in the same diagram, each with a
    ``diagram`` and ``initialize(root_context)`` (e.g. the simulated arm behind an LCM
    driver, ``diagrams.hardware.make_simulated_arm``). ``faults``: ``Fault``s injected
    between the station's contour and the servo's (``systems.fault_injector``, seeded by
    ``seed``). ``target_pose``, ``target_points``: where the target contour was recorded
    and the object's points there (display only: a spatial scene's 2-D target drawn at
    the plate's depth there, or the cable's). ``target_outline``: the object's outline
    at the target (``Recorded.outline``), which a sensor that tells occlusions fills
    hidden stretches from."""
    K = scenario.servo.num_samples
    target_contour = np.asarray(target_contour, dtype=float)
    size = scenario.servo.contour_size
    if target_contour.shape != (size,) or not np.all(np.isfinite(target_contour)):
        kind = "3K: an RGB-D" if size == 3 * K else "2K: a 2-D"
        raise ValueError(f"target contour must be {size} finite numbers ({kind} contour's)")
    builder = DiagramBuilder()
    station = make_station(scenario, meshcat)
    station_system = builder.AddNamedSystem("station", station.diagram)
    measured = scenario.estimator_pose == "measured"
    held_kind = scenario.object
    servo = builder.AddNamedSystem("servo", make_servo_diagram(
        scenario.servo, scenario.method, scenario.object_length,
        scenario.initial_pose_array(), seed, measured_pose_input=measured,
        workspace=scenario.servo_workspace(),
        closed_contour=held_kind.closed_contour, camera=station.camera,
        plane_height=held_kind.contour_height(),
        camera_resolution_px=scenario.sensor.resolution_px,
        max_sample_error_px=scenario.sample_error_bound()))
    target = builder.AddNamedSystem("target_contour", ConstantVectorSource(target_contour))
    contour = station_system.GetOutputPort("contour")
    if faults:
        injector = builder.AddNamedSystem("fault_injector", FaultInjector(
            faults, K, (station.camera.width, station.camera.height), scenario.servo.period,
            seed, scenario.servo.coordinates_per_sample))
        builder.Connect(contour, injector.get_contour_input_port())
        contour = injector.get_contour_output_port()
    builder.Connect(contour, servo.GetInputPort("contour"))
    builder.Connect(target.get_output_port(), servo.GetInputPort("target_contour"))
    builder.Connect(servo.GetOutputPort("pose_command"),
                    station_system.GetInputPort("pose_command"))
    if measured:
        builder.Connect(station_system.GetOutputPort("gripper_pose"), servo.GetInputPort("pose"))
    # Converged only with the robot where its command is: the servo reads the measured pose.
    builder.Connect(station_system.GetOutputPort("gripper_pose"),
                    servo.GetInputPort("measured_pose"))
    for j in range(station_system.num_output_ports()):
        port = station_system.get_output_port(j)
        builder.ExportOutput(port, port.get_name())
    for name in SERVO_OUTPUTS:
        builder.ExportOutput(servo.GetOutputPort(name), name)
    sources = {"servo": servo, "station": station_system}
    period = scenario.servo.period
    loggers = {}
    if station.diagram.HasOutputPort("object_points") and "object_points" not in log:
        log = (*log, "object_points")  # the true shape, where the plant knows it
    for name in ("hidden_fraction", "true_hidden_fraction"):  # what an occluder hides
        if station.diagram.HasOutputPort(name) and name not in log:
            log = (*log, name)
    for name in log:
        source = sources[LOGGED.get(name, "station")]
        loggers[name] = LogVectorOutput(source.GetOutputPort(name), builder, period)
        loggers[name].set_name(f"log_{name}")
    for j, part in enumerate(companions):
        builder.AddNamedSystem(f"companion_{j}", part.diagram)
    if meshcat is not None:
        shown, weight = target_contour, scenario.servo.depth_weight if size == 3 * K else None
        if weight is None and target_pose is not None and scenario.servo.pose_space.spatial:
            uv = target_contour.reshape(-1, 2)
            if hasattr(held_kind, "contour_plane"):  # a plate's plane
                plane = held_kind.contour_plane(pose_to_transform(target_pose, 0.0, SPATIAL))
                depths = plane_depths(station.camera, uv, *plane)
            else:  # a cable's centre line
                depths = None if target_points is None else curve_depths(
                    station.camera, uv, np.asarray(target_points).reshape(-1, 3))
            shown, weight = rgbd_contour(target_contour, depths, 1.0), 1.0
        show_target_contour(meshcat, station.camera, shown, held_kind.contour_height(), weight,
                            held_kind.closed_contour)
    diagram = builder.Build()
    diagram.set_name(f"closed_loop_{scenario.name}")
    return ClosedLoop(scenario, station, servo, diagram, target_contour, loggers, seed,
                      tuple(companions), target_outline)


def occlusion_summary(hidden: np.ndarray | None, truth: np.ndarray | None) -> dict:
    """What a run's sensor found hidden per frame (``hidden``: the share of samples; None:
    it tells none) and what the occluder hid (``truth``: the projection's; None: not
    known): the largest and the final share and the frames with any, of each."""
    summary = {}
    for prefix, values in (("", hidden), ("true_", truth)):
        if values is None:
            continue
        values = values[np.isfinite(values)]  # a frame without the object: not known
        summary.update({
            f"max_{prefix}hidden_fraction": float(np.max(values, initial=0.0)),
            f"final_{prefix}hidden_fraction": float(values[-1]) if values.size else 0.0,
            f"frames_{prefix}hidden": int(np.count_nonzero(values > 0))})
    return summary


def target_noise_seed(seed: int) -> int:
    """The seed of the target recording's contour noise for a run seeded ``seed``: its
    own stream (the same stream as the loop's would repeat the loop's draws)."""
    return int(np.random.SeedSequence([seed, 2]).generate_state(1)[0])


def _monitor(loop: ClosedLoop, bar, debug_frames: Path | None, debug_every: int):
    """The run's monitor: at each sampling instant, end the run when the servo's Context
    says so (stalled, terminated + the post-termination iterations, or the cap)."""
    scenario, controller = loop.scenario, loop.controller
    period, cap = scenario.servo.period, scenario.max_iterations
    after = scenario.post_termination_iterations
    ase_port = loop.diagram.GetOutputPort("ase")
    # A real arm: the run waits for its first valid status, then ends (no pose made up).
    status_port = loop.diagram.GetOutputPort("robot_status_received") \
        if loop.diagram.HasOutputPort("robot_status_received") else None
    status_timeout = getattr(scenario.driver, "status_timeout", np.inf)

    def monitor(root):
        time_now = root.get_time()
        if abs(time_now - round(time_now / period) * period) > 1e-9:
            return EventStatus.DidNothing()  # between sampling instants (most plant steps)
        context = controller.GetMyContextFromRoot(root)
        frame = controller.frame(context)  # decisions so far: iteration `frame - 1` is logged
        if frame == 0 or abs(root.get_time() - frame * period) > 1e-9:
            return EventStatus.DidNothing()
        phase = controller.phase(context)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(ase=f"{ase_port.Eval(root)[0]:.3f}", status=phase.name.lower())
        if debug_frames is not None and (frame - 1) % debug_every == 0:
            _debug_frame(loop, root, frame - 1, debug_frames)
        terminated = controller.termination_frame(context)
        if phase in (ServoStatus.STALLED, ServoStatus.LOST) or frame >= cap or (
                terminated is not None and frame > terminated + after):
            return EventStatus.ReachedTermination(controller, phase.name.lower())
        if status_port is not None and time_now >= status_timeout and \
                status_port.Eval(root)[0] == 0:
            return EventStatus.ReachedTermination(controller, "no robot status")
        return EventStatus.Succeeded()

    return monitor


def _debug_frame(loop: ClosedLoop, root, iteration: int, directory: Path) -> None:
    diagram, camera = loop.diagram, loop.station.camera
    image = None
    if diagram.HasOutputPort("color_image"):
        image = np.asarray(diagram.GetOutputPort("color_image").Eval(root).data)
    status = ServoStatus(int(diagram.GetOutputPort("status").Eval(root)[0]))
    image_part = 2 * loop.scenario.servo.num_samples  # an RGB-D contour's (u, v)
    save_debug_frame(image, (camera.width, camera.height), loop.scenario.object.closed_contour,
                     loop.target_contour[:image_part],
                     diagram.GetOutputPort("contour").Eval(root)[:image_part],
                     iteration, status, float(diagram.GetOutputPort("ase").Eval(root)[0]),
                     Path(directory) / f"frame_{iteration:05d}.png")


def _lcm_record(result: dict, diagram, root) -> None:
    """A real arm's bus in the result: the valid statuses, the messages dropped per reason
    (``diagrams.lcm_guard``); a run that never heard the arm says so and has no pose."""
    received = int(diagram.GetOutputPort("robot_status_received").Eval(root)[0])
    dropped = diagram.GetOutputPort("lcm_dropped").Eval(root).reshape(2, -1)
    result["lcm"] = {"statuses_received": received, "dropped": {
        channel: {reason: int(n) for reason, n in zip(REASONS, counts, strict=True)}
        for channel, counts in zip(("status", "image"), dropped, strict=True)}}
    if received == 0:
        result.update(status="no_robot_status", converged=False, final_pose=None,
                      final_pose_error=None, pose=[None] * len(result["pose"]))


def run(scenario: Scenario, seed: int = 0, target_offset=None,
        target_contour: np.ndarray | None = None, progress: bool = False,
        meshcat: Meshcat | None = None, record: Path | None = None,
        realtime_rate: float = 0.0, debug_frames: Path | None = None,
        debug_every: int = 10, log_contours: bool = False, companions=(),
        faults=()) -> dict:
    """Simulate one servo run of ``scenario`` (its ``method``); returns the
    ``result.json`` dictionary.

    The target is recorded as in the paper's experiments (move by ``target_offset``,
    the scenario's unless given, settle, record, come back); ``target_contour``
    replaces it (e.g. an unreachable shape; the offset then only serves the reported
    pose error). With ``meshcat`` the
    run is drawn there, with ``record`` also saved as a self-contained replay (HTML);
    ``realtime_rate`` > 0 paces the simulation. ``debug_frames``: every
    ``debug_every``-th iteration's camera view with the contours, as PNG.
    ``log_contours`` adds ``contour``, the contour the servo saw at each sampling
    instant (from t = 0), to the result. ``companions``, ``faults``: see
    ``build_closed_loop``.

    Ctrl-C or an error during the simulation raises ``RunInterrupted`` carrying the
    result so far (status ``interrupted`` or ``error``); nothing is lost.

    The run stops at termination (plus ``post_termination_iterations``), when the
    servo stalls, or at ``max_iterations``. It is a pure function of its arguments
    (the plant, sensor and servo are deterministic, the initial motions seeded).
    """
    start = time.perf_counter()
    target_offset = np.asarray(scenario.target_offset if target_offset is None
                               else target_offset, dtype=float)
    space = scenario.servo.pose_space
    if target_offset.shape != (space.dimension,) or not np.all(np.isfinite(target_offset)):
        names = "dx dy dz droll dpitch dyaw" if space.spatial else "dx dy dtheta"
        raise ValueError(f"target offset of a {space.name} scenario must be "
                         f"{space.dimension} finite numbers: {names}")
    target_pose = scenario.target_pose(target_offset)
    recorded, target_points, target_outline = target_contour is None, None, None
    if recorded:
        if scenario.driver.kind != "simulated":
            raise ValueError("with a real arm the target contour is given (record it with "
                             "the arm at the target pose); it is not simulated")
        target_contour, target_points, target_outline = record_target(
            scenario, target_pose, target_noise_seed(seed))
    log = (*LOGGED, "contour") if log_contours else tuple(LOGGED)
    loop = build_closed_loop(scenario, target_contour, seed, meshcat, log, companions, faults,
                             target_pose if recorded else None, target_points,
                             target_outline)
    simulator = Simulator(loop.diagram, loop.create_context())
    simulator.set_target_realtime_rate(realtime_rate)
    bar = tqdm(total=scenario.max_iterations, unit="it", desc=f"{scenario.name}/"
               f"{scenario.method}") if progress else None
    simulator.set_monitor(_monitor(loop, bar, debug_frames, debug_every))
    if meshcat is not None and record is not None:
        meshcat.StartRecording(frames_per_second=1.0 / scenario.servo.period)
    servo_start = time.perf_counter()
    failure = None
    try:
        simulator.Initialize()
        simulator.AdvanceTo((scenario.max_iterations + 1) * scenario.servo.period)
    except (KeyboardInterrupt, Exception) as error:  # the result so far is kept
        failure = error
    finally:
        # The monitor closes over the loop; held in C++, that cycle is invisible to Python's
        # garbage collector and would keep every run's diagram alive (a sweep's workers grew
        # by 11 MB per rendered run).
        simulator.clear_monitor()
        if bar is not None:  # a run that ended early ends at 100 %, not at n / cap
            bar.total = bar.n
            bar.refresh()
            bar.close()
    servo_wall = time.perf_counter() - servo_start
    if failure is None and meshcat is not None and record is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        html = meshcat.StaticHtml()
        write_atomically(Path(record), lambda temporary: temporary.write_text(html))
    root = simulator.get_context()
    controller_context = loop.controller.GetMyContextFromRoot(root)
    counts = loop.diagram.GetOutputPort("frame_counts").Eval(root)
    result = summarize(
        scenario_name=scenario.name, method=scenario.method, seed=seed,
        robot=scenario.robot.kind, sensor=scenario.sensor.kind, servo=scenario.servo,
        target_offset=target_offset, target_pose=target_pose,
        ase=loop.log("ase", root)[1:, 0], status=loop.log("status", root)[1:, 0],
        depth_error=loop.log("depth_error", root)[1:, 0],
        max_sample_error=loop.log("max_sample_error", root)[1:, 0],
        lag=loop.log("tracking_lag", root)[1:],
        commands=loop.log("pose_command", root)[1:], poses=loop.log("gripper_pose", root),
        termination_iteration=loop.controller.termination_frame(controller_context),
        params=scenario_as_dict(scenario),
        frames={v.name.lower(): int(counts[v]) for v in FrameVerdict},
        recoveries=loop.controller.recoveries(controller_context),
        settles=loop.controller.settles(controller_context),
        bounds={"max_sample_error_px": loop.controller.max_sample_error_bound,
                "lag": loop.controller.lag_bound},
        contours={"final": loop.controller.get_latest_contour_input_port().Eval(
            controller_context), "target": loop.target_contour},
        object_points=loop.log("object_points", root) if "object_points" in loop.loggers
        else None, target_points=target_points)
    result["faults"] = [str(fault) for fault in faults]
    if "hidden_fraction" in loop.loggers or "true_hidden_fraction" in loop.loggers:
        result["occlusion"] = occlusion_summary(
            *(loop.log(name, root)[1:, 0] if name in loop.loggers else None
              for name in ("hidden_fraction", "true_hidden_fraction")))
    if loop.diagram.HasOutputPort("robot_status_received"):
        _lcm_record(result, loop.diagram, root)
    if log_contours:
        result["contour"] = loop.log("contour", root).tolist()
    result.update(wall_time_s=time.perf_counter() - start, servo_wall_time_s=servo_wall,
                  simulated_time_s=root.get_time())
    if failure is not None:
        interrupted = isinstance(failure, KeyboardInterrupt)
        result["status"] = "interrupted" if interrupted else "error"
        result["error"] = f"interrupted ({interrupt_reason(failure)})" if interrupted else \
            f"{type(failure).__name__}: {' '.join(str(failure).split())}"
        raise RunInterrupted(result, failure) from failure
    return result
