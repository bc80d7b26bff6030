"""Timing of the servo: the core step against its numpy floor, the servo as it runs in
the loop, and whole scenes (``--check`` names them).

    python -m benchmarks.servo_step [--repeats 3000] [--iterations 200] [--json FILE]

* core step: PCA of the window + interaction matrix estimate + local target
  (Algorithm 1) + control law, K = 50, M = 5, k = n = 3, on realistic data (the pure
  numpy functions the LeafSystems call), its growth from K = 50 to K = 400, and the
  spatial core step (m = 6, an RGB-D contour of 3K, M = 8, k = 6, the poses' twists on
  SO(3)) against the planar one;
* floor: a minimal numpy version of the same math (numpy's thin SVD and solve,
  Algorithm 1 in the window's span with the residual norm, the control law), nothing
  else: the yardstick of the core step (which calls LAPACK directly for the SVD and
  the Cholesky solve, so it can come out below it); core, floor and K = 400 are
  timed interleaved, call by call, in one run;
* servo diagram step: one servo period through the Drake servo subdiagram (frame
  gate, PCA feature, estimator, controller), ports and caches included, on a new
  contour each time;
* scenes: the box (gantry, projected), the cable (arm, projected), the cable (arm,
  rendered), box_arm (arm, rendered), plate_6dof (projected RGB-D; rendered 2-D and
  RGB-D), cable_3d and sponge_6dof (projected RGB-D, rendered 2-D), and with ``--gl``
  the rendered cable and box_arm again with RenderEngineGl instead of RenderEngineVtk
  (an X display is needed: ``xvfb-run -a``): servo iterations per second of
  ``diagrams.run.run`` (start-up excluded), the real-time factor (simulated time /
  wall time of the loop), the start-up (scene build and target recording) to the
  first servo iteration, and the Python share of the loop (``python_share``: our
  LeafSystems against Drake's C++, from a profile of a shorter run).

Prints medians and p90 (scenes: one run each, a mean over its iterations) and writes
the same figures with ``--json`` (``core_step_us``, ``floor_step_us``,
``core_over_floor``, ``core_step_p90_us``, ``k400_over_k50``, ``spatial_core_step_us``,
``spatial_over_planar``,
``servo_diagram_step_us``, ``servo_diagram_step_p90_us``, per scene
``iterations_per_s``, ``real_time_factor``, ``startup_s``, ``python_share``;
``depth_frame_ms``: what the
depth image of an RGB-D contour adds to a rendered frame, from the rendered plate's two
scenes; ``sensing``: per frame of the rendered plate_6dof, the colour and depth render
with the camera at its pixels and supersampled 2 x 2 (``render_ms``, with RenderEngineGl
too under ``--gl``), the extractor with the pixel and the sub-pixel outline and the
depth-detected occlusions' (``extract_ms``) and the depth reader's nearest and inward
readings (``depth_ms``), medians over ``SENSING_FRAMES`` frames).
"""

import os
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.common import table
from diagrams.cli import (
    OneLineErrorParser,
    count,
    description,
    path_text,
    show_progress,
    writable_file,
)
from diagrams.overrides import Override
from diagrams.results import write_json_atomically
from diagrams.run import run
from diagrams.scenario import load_scenario
from diagrams.servo import ServoConfig, make_servo_diagram
from systems.control_law import control_motion
from systems.interaction_matrix_estimator import estimate_inverse_interaction_matrix
from systems.local_target import local_target
from systems.pca_feature import pca_subspace, project
from systems.pose_space import PLANAR, SPATIAL

FRAME = 1.0 / 30.0
#: The rendered plate with the 2-D and the RGB-D contour: the depth image's cost per frame
#: (one more render, and the samples' depths) is the difference of their periods.
PLATE_2D, PLATE_RGBD = ("plate_6dof, arm, rendered (VTK), 2-D",
                        "plate_6dof, arm, rendered (VTK), RGB-D")
#: (name, scenario, robot, sensor, settings)
SCENES = (("box, gantry, projected", "box", "gantry", "projected", ()),
          ("cable, arm, projected", "cable", "arm", "projected", ()),
          ("cable, arm, rendered (VTK)", "cable", "arm", "rendered", ()),
          ("box_arm, arm, rendered (VTK)", "box_arm", "arm", "rendered", ()),
          ("plate_6dof, arm, projected, RGB-D", "plate_6dof", "arm", "projected",
           ("servo.contour=rgbd",)),
          (PLATE_2D, "plate_6dof", "arm", "rendered", ()),
          (PLATE_RGBD, "plate_6dof", "arm", "rendered", ("servo.contour=rgbd",)),
          ("cable_3d, arm, projected, RGB-D", "cable_3d", "arm", "projected",
           ("servo.contour=rgbd",)),
          ("cable_3d, arm, rendered (VTK), 2-D", "cable_3d", "arm", "rendered", ()),
          ("sponge_6dof, arm, projected, RGB-D", "sponge_6dof", "arm", "projected",
           ("servo.contour=rgbd",)),
          ("sponge_6dof, arm, rendered (VTK), 2-D", "sponge_6dof", "arm", "rendered", ()))
#: plate_6dof_occluded's bar, in place from the start (sensing_costs).
BAR_IN_PLACE = ("size: [0.04, 0.6, 0.04], start: [0.35, -0.22, 0.36], "
                "end: [0.35, -0.22, 0.36], start_time: 0.0, duration: 1.0")
#: Frames each sensing stage is timed over (sensing_costs).
SENSING_FRAMES = 30
#: Servo iterations of the profiled run that measures a scene's Python share.
PROFILED_ITERATIONS = 60
#: With --gl (an X display: xvfb-run -a ...), the rendered scenes again with OpenGL.
GL = ("camera.renderer_class=!RenderEngineGlParams {lights: [{type: point, frame: camera, "
      "position: [0, 0, 0], intensity: 1.0}]}")
GL_SCENES = (("cable, arm, rendered (GL)", "cable", "arm", "rendered", (GL,)),
             ("box_arm, arm, rendered (GL)", "box_arm", "arm", "rendered", (GL,)))


def core_data(K: int = 50, M: int = 5, seed: int = 0):
    """A window of M+1 contours of a linear object (plus noise), its poses, a target."""
    rng = np.random.default_rng(seed)
    A = rng.normal(scale=300.0, size=(2 * K, 3))
    poses = np.cumsum(rng.uniform(-1, 1, size=(M + 1, 3)) * [0.015, 0.015, 0.087], axis=0).T
    window = 300.0 + A @ poses + rng.normal(scale=0.2, size=(2 * K, M + 1))
    target = 300.0 + A @ np.array([0.05, 0.03, 0.2])
    return window, poses, target


def spatial_core_data(K: int = 50, M: int = 8, seed: int = 0):
    """The same for m = 6 and an RGB-D contour (3K): a window of M+1 contours of a linear
    object, its spatial poses (position and unit quaternion, 7 x (M+1)), a target."""
    rng = np.random.default_rng(seed)
    A = rng.normal(scale=300.0, size=(3 * K, 6))
    poses = [np.array([0.5, 0.0, 0.1, 0.0, 1.0, 0.0, 0.0])]
    for _ in range(M):
        poses.append(SPATIAL.step(poses[-1], rng.uniform(-1, 1, 6) * SPATIAL.amplitudes(
            0.015, 0.087)))
    poses = np.column_stack(poses)
    twists = np.concatenate([np.zeros((6, 1)), np.cumsum(SPATIAL.differences(poses), axis=1)],
                            axis=1)
    window = 300.0 + A @ twists + rng.normal(scale=0.2, size=(3 * K, M + 1))
    target = 300.0 + A @ np.array([0.02, -0.01, 0.03, 0.2, -0.15, 0.1])
    return window, poses, target, 6, SPATIAL


def core_step(window, poses, target, k: int = 3, space=PLANAR) -> np.ndarray:
    """The servo's functions, as the LeafSystems call them (``space``: the poses')."""
    subspace = pca_subspace(window)
    S = project(subspace, window, k)
    G = estimate_inverse_interaction_matrix(S[:, 1:] - S[:, :-1], space.differences(poses),
                                            0.01)
    s_star = local_target(subspace.basis, subspace.mean, window[:, -1], target, k).feature
    return control_motion(G, S[:, -1], s_star, 0.01)


_ETAS = np.arange(1.0, 17.0)


def floor_step(window, poses, target, k: int = 3) -> np.ndarray:
    """The same math with nothing else (no checks, no sign convention, no eta cap)."""
    mean = window.mean(axis=1)
    centered = window - mean[:, None]
    U = np.linalg.svd(centered, full_matrices=False)[0]
    S = U[:, :k].T @ centered
    dS, dR = S[:, 1:] - S[:, :-1], poses[:, 1:] - poses[:, :-1]
    G = np.linalg.solve(dS @ dS.T + 0.01 * np.eye(k), dS @ dR.T).T
    e = target - window[:, -1]
    current, error = U.T @ centered[:, -1], U.T @ e
    projection = current + error / _ETAS[:, None]
    energy = projection**2
    psi = energy[:, :k].sum(axis=1) / (energy.sum(axis=1) + (e @ e - error @ error) / _ETAS**2)
    j = np.flatnonzero((psi >= 0.8) | (psi < np.concatenate([[0.0], psi[:-1]])))[0]
    return -0.01 * G @ (S[:, -1] - projection[j, :k])


def timed(calls, repeats: int) -> np.ndarray:
    """Seconds per call (repeats x len(calls)), the calls interleaved one by one so
    that each sees the same machine (clock frequency, other load)."""
    times = np.empty((repeats, len(calls)))
    for j in range(repeats):
        for i, call in enumerate(calls):
            start = time.perf_counter()
            call()
            times[j, i] = time.perf_counter() - start
    return times


def servo_diagram_step_times(repeats: int) -> np.ndarray:
    config = ServoConfig(hold_on_convergence=False, termination="paper", recoveries=0)
    servo = make_servo_diagram(config, "pca-inverse", object_length=0.3)
    context = servo.CreateDefaultContext()
    rng = np.random.default_rng(1)
    base = rng.uniform(100, 500, size=2 * config.num_samples)
    servo.GetInputPort("target_contour").FixValue(context, base + 50.0)
    # The sampling instant (gate, PCA feature, estimator: one update from the same
    # state), then the controller's decision at the latency.
    instants = [[servo.GetSubsystemByName(name) for name in group] for group in (
        ("frame_gate", "pca_feature", "interaction_matrix_estimator"), ("servo_controller",))]
    instants = [[(stage, stage.GetMyMutableContextFromRoot(context)) for stage in group]
                for group in instants]
    times = np.empty(repeats)
    for j in range(repeats):
        servo.GetInputPort("contour").FixValue(context,
                                               base + rng.normal(scale=2.0, size=base.size))
        start = time.perf_counter()
        for group in instants:
            updates = [stage.EvalUniquePeriodicDiscreteUpdate(c) for stage, c in group]
            for (_, stage_context), update in zip(group, updates, strict=True):
                stage_context.SetDiscreteState(update)
        times[j] = time.perf_counter() - start
    return times[config.window_size + 1:]


def scene_figures(scenario_name: str, robot: str, sensor: str, settings,
                  iterations: int) -> dict:
    """One run of ``iterations`` servo periods (servoing throughout: no hold, no stall,
    the paper's termination rule): its rates."""
    texts = (*settings, "servo.hold_on_convergence=false", "servo.stall_iterations=0",
             "servo.recoveries=0", "servo.termination=paper", f"max_iterations={iterations}",
             f"post_termination_iterations={iterations}")
    scenario = load_scenario(scenario_name, [Override.set(text) for text in texts],
                             robot=robot, sensor=sensor)
    result = run(scenario, 0)
    frames, loop = len(result["ase"]), result["servo_wall_time_s"]
    scenario.max_iterations = scenario.post_termination_iterations = min(
        iterations, PROFILED_ITERATIONS)
    return {"iterations_per_s": frames / loop,
            "real_time_factor": frames * scenario.servo.period / loop,
            "startup_s": result["wall_time_s"] - loop, "iterations": frames,
            "python_share": python_share(scenario)}


def python_share(scenario) -> float:
    """The share of the simulation loop (``Simulator.AdvanceTo``) spent in our code: our
    LeafSystems' callbacks and the numpy and OpenCV they call, from a profile of one run
    (the self time of every call made within the loop, by call edge, that is not
    Drake's); the rest is Drake's C++ (the plant, SAP, the renderer, the framework). An
    upper bound: the profiler's own cost per Python call lands on our side."""
    import cProfile
    import pstats

    profile = cProfile.Profile()
    profile.enable()
    run(scenario, 0)
    profile.disable()
    stats = pstats.Stats(profile).stats  # function -> (calls, ..., cumulative, callers)
    callees: dict = {}
    for function, entry in stats.items():
        for caller, edge in entry[4].items():
            callees.setdefault(caller, []).append((function, edge[2]))  # its self time
    loop = next(key for key in stats if key[2].endswith("AdvanceTo>"))
    ours, seen, stack = 0.0, {loop}, [loop]
    while stack:
        for function, self_time in callees.get(stack.pop(), []):
            if "pydrake" not in function[0] and "pydrake" not in function[2]:
                ours += self_time
            if function not in seen:
                seen.add(function)
                stack.append(function)
    return float(ours / stats[loop][3])


def _median_ms(call, frames: int) -> float:
    """Median wall time (ms) of ``call(frame)`` over ``frames`` frames."""
    times = []
    for frame in range(frames):
        start = time.perf_counter()
        call(frame)
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def _rendered_plate(settings, frames: int) -> tuple[float, tuple]:
    """The rendered plate_6dof RGB-D station with ``settings``: the median time (ms) of its
    colour and depth render (the plate moved by a micrometre each frame, so that nothing
    is cached), and its first frame (colour, depth, grasp pixel, K). The station is gone
    on return (one renderer alive at a time: two OpenGL contexts in a process fail)."""
    from diagrams.station import OpenLoop, make_station

    scenario = load_scenario("plate_6dof", [Override.set(text) for text in (
        "servo.contour=rgbd", *settings)], sensor="rendered")
    loop = OpenLoop(make_station(scenario, tracking=False))
    plant, diagram = loop.station.plant, loop.station.diagram
    plant_context = plant.GetMyMutableContextFromRoot(loop.context)
    q = plant.GetPositions(plant_context)

    def render_frame(frame):
        plant.SetPositions(plant_context, q + 1e-6 * (frame % 2))
        diagram.GetOutputPort("color_image").Eval(loop.context)
        diagram.GetOutputPort("depth_image").Eval(loop.context)

    ms = _median_ms(render_frame, frames)
    first = (np.array(diagram.GetOutputPort("color_image").Eval(loop.context).data),
             np.array(diagram.GetOutputPort("depth_image").Eval(loop.context).data),
             loop.station.camera.project(np.zeros((1, 3)))[0], scenario.servo.num_samples)
    return ms, first


def sensing_costs(frames: int = SENSING_FRAMES, gl: bool = False) -> dict:
    """Per frame (ms, medians over ``frames``) of the rendered plate_6dof RGB-D station:
    the render of the colour and depth images at the camera's pixels and supersampled 2 x 2
    (``_rendered_plate``; with ``gl`` by RenderEngineGl too), the closed-contour extraction
    with each ``EDGES`` outline and the depth reader's each ``DEPTH_READINGS``, on the same
    image."""
    from diagrams.rendering import DEPTH_RANGE
    from systems.appearance import BLUE_HSV
    from systems.contour_depth import DEPTH_READINGS, inward_depths, sampled_depths
    from systems.contour_extractor import EDGES, extract_closed_contour
    from systems.occluded_outline import extract_occluded_contour

    renders, first = {}, None
    for label, settings in (("pixels", ()), ("2x2", ("camera.supersampling=2",)),
                            *((("pixels, GL", (GL,)), ("2x2, GL", (GL,
                                                                  "camera.supersampling=2")))
                              if gl else ())):
        renders[label], frame = _rendered_plate(settings, frames)
        first = first or frame
    rgb, depth, grasp, K = first
    extract = {edges: _median_ms(lambda _, edges=edges: extract_closed_contour(
        rgb, grasp, K, edges=edges), frames) for edges in EDGES}
    # The depth-detected occlusions: on the same frame (nothing hidden), and behind the
    # bar of plate_6dof_occluded (in place from the start), the whole outline remembered.
    _, barred = _rendered_plate((f"occluder={{{BAR_IN_PLACE}}}",), 1)
    memory = extract_occluded_contour(rgb, depth[:, :, 0], grasp, K, *BLUE_HSV,
                                      DEPTH_RANGE)[2]
    extract["occlusions by depth, nothing hidden"] = _median_ms(
        lambda _: extract_occluded_contour(rgb, depth[:, :, 0], grasp, K, *BLUE_HSV,
                                           DEPTH_RANGE, memory), frames)
    extract["occlusions by depth, behind the bar"] = _median_ms(
        lambda _: extract_occluded_contour(barred[0], barred[1][:, :, 0], grasp, K,
                                           *BLUE_HSV, DEPTH_RANGE, memory), frames)
    uv = extract_closed_contour(rgb, grasp, K)[0].reshape(K, 2)
    readers = {"nearest": lambda _: sampled_depths(depth, uv, 0.06, 4.9),
               "inward": lambda _: inward_depths(depth, uv, True, 0.06, 4.9)}
    return {"render_ms": renders, "extract_ms": extract,
            "depth_ms": {reading: _median_ms(readers[reading], frames)
                         for reading in DEPTH_READINGS}}


def machine() -> dict:
    """When and on what the figures were taken: the date, the load average, the cores."""
    return {"date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg()[0],
            "cores": os.cpu_count()}


def render(figures: dict) -> list[tuple[str, str]]:
    """The docs' tables of a ``--json`` file (``benchmarks.tables``)."""
    core = [["servo core step, K = 50 (thin PCA, Tikhonov estimate, Algorithm 1, control "
             "law)", f"{figures['core_step_us']:.0f} us", f"{figures['core_step_p90_us']:.0f} us"],
            ["a minimal numpy version of the same math (`floor_step`)",
             f"{figures['floor_step_us']:.0f} us", f"{figures['floor_step_p90_us']:.0f} us"],
            ["core / floor", f"{figures['core_over_floor']:.2f}x", ""],
            ["core step, K = 400 / K = 50",
             f"{figures['k400_over_k50']:.2f}x ({figures['k400_core_step_us']:.0f} us)", ""],
            ["core step, m = 6 with an RGB-D contour (3K = 150, M = 8, k = 6, the twists on "
             "SO(3))", f"{figures['spatial_core_step_us']:.0f} us",
             f"{figures['spatial_core_step_p90_us']:.0f} us"],
            ["core step, m = 6 RGB-D / planar", f"{figures['spatial_over_planar']:.2f}x", ""],
            ["servo diagram step (frame gate, PCA feature, estimator, controller, ports)",
             f"{figures['servo_diagram_step_us']:.0f} us",
             f"{figures['servo_diagram_step_p90_us']:.0f} us"]]
    scenes = [[name, f"{scene['iterations_per_s']:.0f}", f"{scene['real_time_factor']:.2f}",
               f"{scene['startup_s']:.2f} s",
               f"{scene['python_share']:.0%}" if "python_share" in scene else "-"]
              for name, scene in figures["scenes"].items()]
    when = figures["machine"]
    depth = (f"\n\nThe depth image of an RGB-D contour (one more render per frame and each "
             f"sample's depth read from it): {figures['depth_frame_ms']:.1f} ms per frame, the "
             f"difference of the rendered plate's periods with the RGB-D and the 2-D contour.")
    sensing = figures.get("sensing")
    stages = [] if sensing is None else (
        [[f"render (colour and depth), {label}", f"{ms:.1f} ms"]
         for label, ms in sensing["render_ms"].items()] +
        [[f"extraction, {edges}" + (" outline" if edges in ("pixel", "subpixel") else ""),
          f"{ms:.2f} ms"] for edges, ms in sensing["extract_ms"].items()] +
        [[f"depth reading, {reading}", f"{ms:.3f} ms"]
         for reading, ms in sensing["depth_ms"].items()])
    return [("core", table(["figure", "median", "p90"], core)),
            ("sensing", table(["stage, per frame of the rendered plate_6dof (RGB-D)",
                               "median"], stages) if stages else
             "Not measured in this file (the sensing costs came later)."),
            ("scenes", table(["scene", "iterations / s", "x real time (30 fps)",
                               "start-up to the first iteration",
                               "Python share of the loop"], scenes) + depth),
            ("machine", f"Measured {when['date']} on {when['cores']} cores, load average "
                        f"{when['load_average']:.1f} at the end.")]


def summary(samples: np.ndarray) -> tuple[float, float]:
    return 1e6 * float(np.median(samples)), 1e6 * float(np.quantile(samples, 0.9))


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.servo_step",
                                description=description(__doc__))
    parser.add_argument("--repeats", type=count(10), default=3000,
                        help="core steps timed (default 3000, each of core, floor and K = 400; the "
                        "diagram step: a quarter)")
    parser.add_argument("--iterations", type=count(10), default=200,
                        help="servo iterations per scene (default 200)")
    parser.add_argument("--json", type=path_text, default=None, metavar="FILE",
                        help="also write the figures to FILE (JSON)")
    parser.add_argument("--gl", action="store_true",
                        help="also time the rendered scenes with RenderEngineGl (needs an X "
                             "display: xvfb-run -a python -m benchmarks.servo_step --gl)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--check", action="store_true",
                        help="check the flags and the scenes' scenarios, time nothing")
    args = parser.parse_args(argv)
    try:
        if args.json is not None:
            writable_file(args.json, "--json")
        if args.gl and not os.environ.get("DISPLAY"):
            raise ValueError("--gl renders with OpenGL, which needs an X display (DISPLAY is "
                             "not set): run it under xvfb-run -a")
        if args.check:
            for _, name, robot, sensor, settings in SCENES + (GL_SCENES if args.gl else ()):
                load_scenario(name, [Override.set(text) for text in settings], robot=robot,
                              sensor=sensor)
            scenes = SCENES + (GL_SCENES if args.gl else ())
            print(f"would time the core step, the servo diagram step and {len(scenes)} "
                  "scenes: " + "; ".join(scene[0] for scene in scenes))
            return 0
    except ValueError as error:
        parser.error(str(error))
    data50, data400, spatial = core_data(50), core_data(400), spatial_core_data(50)
    calls = (lambda: core_step(*data50), lambda: floor_step(*data50),
             lambda: core_step(*data400), lambda: core_step(*spatial))
    timed(calls, 300)  # warm up (first calls, clock frequency)
    core, floor, core400, core6 = timed(calls, args.repeats).T
    diagram = servo_diagram_step_times(args.repeats // 4)
    figures = {"core_step_us": summary(core)[0], "core_step_p90_us": summary(core)[1],
               "floor_step_us": summary(floor)[0], "floor_step_p90_us": summary(floor)[1],
               "core_over_floor": float(np.median(core) / np.median(floor)),
               "k400_core_step_us": summary(core400)[0],
               "k400_over_k50": float(np.median(core400) / np.median(core)),
               "spatial_core_step_us": summary(core6)[0],
               "spatial_core_step_p90_us": summary(core6)[1],
               "spatial_over_planar": float(np.median(core6) / np.median(core)),
               "servo_diagram_step_us": summary(diagram)[0],
               "servo_diagram_step_p90_us": summary(diagram)[1], "scenes": {}}
    figures["sensing"] = sensing_costs(gl=args.gl)  # first: one renderer alive at a time
    scenes = SCENES + (GL_SCENES if args.gl else ())
    for name, scenario, robot, sensor, settings in tqdm(
            scenes, desc="scenes", disable=not show_progress(args.quiet)):
        figures["scenes"][name] = scene_figures(scenario, robot, sensor, settings,
                                                args.iterations)
    figures["depth_frame_ms"] = 1e3 * (1.0 / figures["scenes"][PLATE_RGBD]["iterations_per_s"]
                                       - 1.0 / figures["scenes"][PLATE_2D]["iterations_per_s"])
    figures["machine"] = machine()
    print(f"{'what':34} {'median':>10} {'p90':>10}")
    for label, key in (("servo core step (K = 50)", "core_step"),
                       ("numpy floor of the same math", "floor_step"),
                       ("servo diagram step (ports)", "servo_diagram_step")):
        print(f"{label:34} {figures[key + '_us']:8.0f}us {figures[key + '_p90_us']:8.0f}us")
    print(f"core / floor {figures['core_over_floor']:.2f}x; K = 400 / K = 50 "
          f"{figures['k400_over_k50']:.2f}x ({figures['k400_core_step_us']:.0f} us); "
          f"m = 6, RGB-D / planar {figures['spatial_over_planar']:.2f}x "
          f"({figures['spatial_core_step_us']:.0f} us)")
    print(f"{'scene':40} {'it/s':>8} {'x real time':>12} {'start-up s':>11}")
    for name, scene in figures["scenes"].items():
        print(f"{name:40} {scene['iterations_per_s']:8.1f} {scene['real_time_factor']:12.2f} "
              f"{scene['startup_s']:11.2f}")
    print(f"the depth image per frame (rendered plate, RGB-D minus 2-D): "
          f"{figures['depth_frame_ms']:.1f} ms")
    if args.json is not None:
        write_json_atomically(Path(args.json), figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
