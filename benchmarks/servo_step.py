"""Timing of the servo: one servo-core step and one full closed-loop iteration.

    python -m benchmarks.servo_step [--repeats 2000] [--iterations 300]

* core step: PCA of the window + interaction matrix estimate + local target
  (Algorithm 1) + control law, K = 50, M = 5, k = n = 3, on realistic data
  (pure numpy functions, as the LeafSystems call them);
* servo diagram step: the same through the Drake servo subdiagram, ports included
  (each stage's periodic update in the order of a servo period, PCA feature,
  estimator, controller, on a new contour);
* full iteration: one servo period of the box scene (plant at 1 ms, projected
  sensor, servo) in ``diagrams.run.run`` (wall time of the run / iterations: a
  mean, since the run loop is Drake's); and the same with the rendered camera
  (RenderEngineVtk, 640x480) and the contour extractor.

Prints medians (means for full iterations), p90 and the ratio to a 30 fps camera
frame (33.3 ms).
"""

import argparse
import sys
import time

import numpy as np

from diagrams.run import run
from diagrams.scenario import load_scenario
from diagrams.servo import ServoConfig, make_servo_diagram
from systems.interaction_matrix_estimator import estimate_inverse_interaction_matrix
from systems.pca_feature import pca_subspace, project
from systems.servo_controller import control_motion, local_target

FRAME = 1.0 / 30.0


def _median_us(samples) -> float:
    return 1e6 * float(np.median(samples))


def core_step_times(repeats: int, K: int = 50, M: int = 5, k: int = 3) -> np.ndarray:
    rng = np.random.default_rng(0)
    A = rng.normal(scale=300.0, size=(2 * K, 3))
    poses = np.cumsum(rng.uniform(-1, 1, size=(M + 1, 3)) * [0.015, 0.015, 0.087], axis=0).T
    window = 300.0 + A @ poses + rng.normal(scale=0.2, size=(2 * K, M + 1))
    target = 300.0 + A @ np.array([0.05, 0.03, 0.2])
    times = np.empty(repeats)
    for j in range(repeats):
        start = time.perf_counter()
        subspace = pca_subspace(window)
        S = project(subspace, window, k)
        G = estimate_inverse_interaction_matrix(np.diff(S, axis=1), np.diff(poses, axis=1), 0.01)
        s_star = local_target(subspace.basis, subspace.mean, window[:, -1], target, k).feature
        control_motion(G, S[:, -1], s_star, 0.01)
        times[j] = time.perf_counter() - start
    return times


def servo_diagram_step_times(repeats: int) -> np.ndarray:
    config = ServoConfig(hold_on_convergence=False)  # keep servoing: time the whole step
    servo = make_servo_diagram(config, "pca-inverse", object_length=0.3)
    context = servo.CreateDefaultContext()
    rng = np.random.default_rng(1)
    base = rng.uniform(100, 500, size=2 * config.num_samples)
    servo.GetInputPort("target_contour").FixValue(context, base + 50.0)
    stages = [servo.GetSubsystemByName(name) for name in (
        "pca_feature", "interaction_matrix_estimator", "servo_controller")]
    stage_contexts = [stage.GetMyMutableContextFromRoot(context) for stage in stages]
    times = np.empty(repeats)
    for j in range(repeats):
        servo.GetInputPort("contour").FixValue(context,
                                               base + rng.normal(scale=2.0, size=base.size))
        start = time.perf_counter()
        for stage, stage_context in zip(stages, stage_contexts, strict=True):
            stage_context.SetDiscreteState(stage.EvalUniquePeriodicDiscreteUpdate(stage_context))
        times[j] = time.perf_counter() - start
    return times[config.window_size + 1:]


def full_iteration_times(iterations: int, sensor: str = "projected") -> np.ndarray:
    """Mean wall time of one servo period of a box run (``iterations`` of them)."""
    scenario = load_scenario("box", sensor=sensor)
    scenario.servo.hold_on_convergence = False  # keep servoing: time the whole step
    scenario.servo.stall_iterations = 0
    scenario.max_iterations = scenario.post_termination_iterations = iterations
    result = run(scenario, 0, (0.05, 0.03, 0.2))
    return np.array([result["servo_wall_time_s"] / len(result["ase"])])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.servo_step",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--iterations", type=int, default=300)
    args = parser.parse_args(argv)
    rows = [
        ("servo core step (numpy)", core_step_times(args.repeats)),
        ("servo diagram step (Drake)", servo_diagram_step_times(args.repeats // 4)),
        ("full iteration, box scene", full_iteration_times(args.iterations)),
        ("full iteration, rendered camera", full_iteration_times(args.iterations // 3,
                                                                 "rendered")),
    ]
    print(f"{'what':32} {'median':>12} {'p90':>12} {'x frame (33.3 ms)':>18}")
    for name, samples in rows:
        median = np.median(samples)
        print(f"{name:32} {_median_us(samples):10.0f}us {1e6 * np.quantile(samples, 0.9):10.0f}us "
              f"{median / FRAME:18.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
