"""The servo for m = 6 (spatial poses, world-frame twists on SO(3)): the estimator
recovers a known k x 6 map from its windows, the paper's M = 5 cannot without lambda, and
a closed loop on a synthetic linear camera converges onto a tilted, lifted target."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.servo import make_servo_diagram
from systems.interaction_matrix_estimator import InteractionMatrixEstimator
from systems.pose_space import SPATIAL, rpy_quaternion
from systems.servo_config import SERVO_METHODS, ServoConfig
from systems.servo_controller import ServoStatus
from tests.conftest import LinearContourPlant, advance_periodic

K = 50
#: The gripper pointing down, 10 cm above the table.
START = np.concatenate([[0.5, 0.0, 0.1], rpy_quaternion([np.pi, 0.0, 0.0])])


def spatial_walk(count: int, seed: int = 0) -> np.ndarray:
    """``count`` poses (7 x count) from START by random twists of the paper's amplitudes
    (5 % of a 0.3 m object, 5 deg per axis)."""
    rng = np.random.default_rng(seed)
    amplitudes = SPATIAL.amplitudes(0.015, np.radians(5.0))
    poses = [START]
    for _ in range(count - 1):
        poses.append(SPATIAL.step(poses[-1], rng.uniform(-1, 1, 6) * amplitudes))
    return np.column_stack(poses)


def estimate_from_walk(window_size: int, tikhonov: float, L: np.ndarray):
    """The estimator's L_hat after a window of the walk whose feature differences are
    exactly L times the twists between consecutive poses."""
    k = L.shape[0]
    config = ServoConfig(window_size=window_size, num_features=min(k, window_size),
                         tikhonov=tikhonov, normalize_motions=False, motion_dimension=6)
    estimator = InteractionMatrixEstimator(config, SERVO_METHODS["pca-direct"], k, 0.3)
    context = estimator.CreateDefaultContext()
    poses = spatial_walk(window_size + 1)
    features = np.concatenate([np.zeros((k, 1)), np.cumsum(
        L @ SPATIAL.differences(poses), axis=1)], axis=1)
    estimator.get_projected_window_input_port().FixValue(context, features.ravel(order="F"))
    for j in range(window_size + 1):
        estimator.get_pose_input_port().FixValue(context, poses[:, j])
        advance_periodic(estimator, context)
    direct = estimator.get_interaction_matrix_output_port().Eval(context).reshape(
        k, 6, order="F")
    inverse = estimator.get_interaction_matrix_inverse_output_port().Eval(context).reshape(
        6, k, order="F")
    return direct, inverse


def test_the_estimator_recovers_a_known_k_by_6_map_from_twists():
    """M = 8 twists span all six DoF: L_hat = L exactly (lambda 0), its inverse the
    pseudo-inverse; with the paper's M = 5 (five twists for six unknowns per row) the
    estimate misses a direction and is wrong, whatever the features."""
    rng = np.random.default_rng(3)  # conditioned within the pseudo-inverse's rcond (0.01)
    L = np.linalg.qr(rng.normal(size=(6, 6)))[0] * [300.0, 250.0, 200.0, 150.0, 100.0, 60.0]
    direct, inverse = estimate_from_walk(8, 0.0, L)
    np.testing.assert_allclose(direct, L, rtol=1e-6, atol=1e-6 * np.abs(L).max())
    np.testing.assert_allclose(inverse, np.linalg.inv(L), rtol=1e-5,
                               atol=1e-6 * np.abs(np.linalg.inv(L)).max())
    short, _ = estimate_from_walk(5, 0.0, L[:5])
    assert np.linalg.matrix_rank(short, tol=1e-6 * np.abs(L).max()) == 5
    assert np.linalg.norm(short - L[:5]) > 0.1 * np.linalg.norm(L[:5])


def linear_camera(seed: int = 7):
    """c0 and a well-conditioned A (2K x 6), pixels per (m, m, m, rad, rad, rad)."""
    rng = np.random.default_rng(seed)
    c0 = rng.uniform(100.0, 500.0, size=2 * K)
    A = np.linalg.qr(rng.normal(size=(2 * K, 6)))[0] * [6000.0, 5000.0, 4000.0, 800.0, 700.0, 600.0]
    return c0, A


def test_a_spatial_closed_loop_on_a_linear_camera_reaches_a_tilted_lifted_target():
    """The contour a linear function of the twist from START (the camera: 2K x 6); the
    target lifted 3 cm, moved 2 and -1 cm and tilted 0.2 / -0.15 rad with a yaw of 0.1:
    M = 8, k = 6, pca-inverse, the adaptive step policy, the default termination:
    converged, the pose within 0.2 mm and 1 mrad of the target's. (pca-direct on the same
    loop also ends below 1 px, but 12 mrad off in roll and pitch; asked for 0.1 px it
    stalls at 0.14 px, 15 mrad of yaw left: the paper's "local minima with higher DOF".)"""
    c0, A = linear_camera()
    target_pose = SPATIAL.step(START, [0.02, -0.01, 0.03, 0.2, -0.15, 0.1])
    config = ServoConfig(window_size=8, num_features=6, motion_dimension=6)
    builder = DiagramBuilder()
    servo = builder.AddSystem(make_servo_diagram(config, "pca-inverse", object_length=0.3, seed=3,
                                                 initial_pose=START))
    plant = builder.AddSystem(LinearContourPlant(c0, A, origin=START))
    target = builder.AddSystem(ConstantVectorSource(c0 + A @ SPATIAL.difference(
        START, target_pose)))
    builder.Connect(servo.GetOutputPort("pose_command"), plant.get_input_port())
    builder.Connect(plant.get_output_port(), servo.GetInputPort("contour"))
    builder.Connect(target.get_output_port(), servo.GetInputPort("target_contour"))
    simulator = Simulator(builder.Build())
    context = servo.GetMyContextFromRoot(simulator.get_context())
    for i in range(200):
        simulator.AdvanceTo((i + 0.5) * config.period)
        if servo.GetOutputPort("status").Eval(context)[0] == ServoStatus.CONVERGED:
            break
    assert servo.GetOutputPort("status").Eval(context)[0] == ServoStatus.CONVERGED
    assert servo.GetOutputPort("ase").Eval(context)[0] < config.ase_threshold
    error = SPATIAL.error(servo.GetOutputPort("pose_command").Eval(context), target_pose)
    assert np.all(np.abs(error[:3]) < 2e-4) and np.all(np.abs(error[3:]) < 1e-3), error
    assert i < 60  # the adaptive policy: tens of iterations, not hundreds


def test_the_motion_dimension_is_3_or_6():
    assert ServoConfig().pose_space.dimension == 3
    assert ServoConfig(motion_dimension=6).motion_amplitudes(0.3).shape == (6,)
    with pytest.raises(ValueError, match="motion_dimension m must be one of"):
        ServoConfig(motion_dimension=4).validate()


def test_the_moments_baseline_refuses_spatial_poses():
    with pytest.raises(ValueError, match="image-moments baseline is planar"):
        make_servo_diagram(ServoConfig(motion_dimension=6), "moments", 0.3,
                           initial_pose=START)
