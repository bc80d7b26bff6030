import numpy as np
import pytest

from systems.interaction_matrix_estimator import (
    InteractionMatrixEstimator,
    broyden_update,
    estimate_interaction_matrix,
    estimate_inverse_interaction_matrix,
)
from systems.servo_config import ServoConfig, ServoMethod
from tests.conftest import advance_periodic

k, n, M = 3, 3, 5
L_TRUE = np.random.default_rng(11).normal(scale=50.0, size=(k, n)) + np.diag([300.0, 250.0,
                                                                               40.0])


def linear_data(L=L_TRUE, columns=M, seed=0):
    dR = np.random.default_rng(seed).uniform(-1, 1, size=(n, columns)) * [[0.015], [0.015],
                                                                          [0.087]]
    return L @ dR, dR


@pytest.mark.parametrize("tikhonov", [0.0, 1e-12])
def test_recovers_known_interaction_matrix_and_inverse_from_noise_free_data(tikhonov):
    dS, dR = linear_data()
    np.testing.assert_allclose(estimate_interaction_matrix(dS, dR, tikhonov), L_TRUE,
                               rtol=1e-6)
    np.testing.assert_allclose(estimate_inverse_interaction_matrix(dS, dR, tikhonov),
                               np.linalg.inv(L_TRUE), rtol=1e-6)


def test_tikhonov_shrinks_towards_zero_but_stays_close_for_small_lambda():
    dS, dR = linear_data()
    L = estimate_interaction_matrix(dS, dR, 1e-6)
    assert np.linalg.norm(L - L_TRUE) / np.linalg.norm(L_TRUE) < 1e-2
    heavy = estimate_interaction_matrix(dS, dR, 10.0)
    assert np.linalg.norm(heavy) < np.linalg.norm(L)


def test_rank_deficient_motions_degrade_gracefully():
    """All motions parallel: only L d is observable; Tikhonov gives a finite estimate that
    is exact along d (up to the shrinkage) and zero across it."""
    d = np.array([1.0, -0.5, 0.2])
    dR = np.outer(d, np.linspace(0.002, 0.01, M))
    dS = L_TRUE @ dR
    for tikhonov in (0.0, 1e-9, 0.01):
        L = estimate_interaction_matrix(dS, dR, tikhonov)
        assert np.all(np.isfinite(L))
        gram = float(np.sum(dR**2)) / (d @ d)  # dR dR^T = gram * d d^T
        shrink = gram * (d @ d) / (gram * (d @ d) + tikhonov)
        np.testing.assert_allclose(L @ d, shrink * (L_TRUE @ d), rtol=1e-6)
        across = np.cross(d, [0.0, 0.0, 1.0])
        np.testing.assert_allclose(L @ across, 0.0, atol=1e-6 * np.linalg.norm(L_TRUE))
    with pytest.raises(ValueError, match=">= 0"):
        estimate_interaction_matrix(dS, dR, -1.0)


def test_broyden_secant_condition_and_fixed_point():
    dS, dR = linear_data()
    J = np.random.default_rng(3).normal(size=(k, n))
    updated = broyden_update(J, dR[:, 0], dS[:, 0], 1.0)
    np.testing.assert_allclose(updated @ dR[:, 0], dS[:, 0])  # beta = 1: secant holds
    np.testing.assert_allclose(broyden_update(L_TRUE, dR[:, 1], dS[:, 1], 0.3), L_TRUE)
    np.testing.assert_array_equal(broyden_update(J, np.zeros(n), dS[:, 0], 0.5), J)


def make_estimator(estimator="receding_horizon", estimate="inverse", object_length=0.3,
                   **config):
    """An estimator of k features; motions scaled by the initial amplitudes of a 30 cm
    object (+-15 mm, +-5 deg) unless ``normalize_motions=False``."""
    return InteractionMatrixEstimator(
        ServoConfig(pseudo_inverse_rcond=1e-6, **config),
        ServoMethod("pca", estimator, estimate, False), k, object_length)


def fill_windows(system, context, poses, S):
    """Feed M+1 (pose, S column) pairs the way the diagram does, one per period."""
    system.get_projected_window_input_port().FixValue(context, S.ravel(order="F"))
    for pose in poses:
        system.get_pose_input_port().FixValue(context, pose)
        advance_periodic(system, context)


def poses_and_features(L=L_TRUE, seed=1):
    steps = np.random.default_rng(seed).uniform(-1, 1, size=(M, n)) * [0.015, 0.015, 0.087]
    poses = np.vstack([np.zeros(n), np.cumsum(steps, axis=0)])
    return poses, L @ poses.T  # S = L r (+ constant, irrelevant for differences)


@pytest.mark.parametrize("estimate", ["direct", "inverse"])
@pytest.mark.parametrize("normalize", [False, True])
def test_system_estimates_from_its_pose_window_and_the_current_projected_window(estimate,
                                                                                normalize):
    system = make_estimator(estimate=estimate, tikhonov=0.0, normalize_motions=normalize)
    context = system.CreateDefaultContext()
    poses, S = poses_and_features()
    fill_windows(system, context, poses, S)
    np.testing.assert_allclose(system.pose_window(context), poses.T)
    L = system.get_interaction_matrix_output_port().Eval(context).reshape(k, n, order="F")
    L_inv = system.get_interaction_matrix_inverse_output_port().Eval(context).reshape(
        n, k, order="F")
    np.testing.assert_allclose(L, L_TRUE, rtol=1e-6)
    np.testing.assert_allclose(L_inv, np.linalg.inv(L_TRUE), rtol=1e-6)


def test_projected_window_is_used_as_given_each_period():
    """A new basis changes S_i: the estimate follows immediately (no memory of old bases)."""
    system = make_estimator(tikhonov=0.0)
    context = system.CreateDefaultContext()
    poses, S = poses_and_features()
    fill_windows(system, context, poses, S)
    Q = np.linalg.qr(np.random.default_rng(2).normal(size=(k, k)))[0]  # another basis
    system.get_projected_window_input_port().FixValue(context, (Q @ S).ravel(order="F"))
    L = system.get_interaction_matrix_output_port().Eval(context).reshape(k, n, order="F")
    np.testing.assert_allclose(L, Q @ L_TRUE, rtol=1e-6)


def test_broyden_mode_initialises_from_the_window_then_updates():
    system = make_estimator("broyden", "direct", tikhonov=0.0, broyden_gain=1.0)
    context = system.CreateDefaultContext()
    poses, S = poses_and_features()
    fill_windows(system, context, poses, S)
    L0 = system.get_interaction_matrix_output_port().Eval(context).reshape(k, n, order="F")
    np.testing.assert_allclose(L0, L_TRUE, rtol=1e-6)  # receding-horizon initialisation
    # The features now come from a *different* linear map: Broyden only adapts along the
    # latest motion (secant condition), it does not re-fit the window.
    L_new = L_TRUE + 100.0 * np.eye(k)
    new_pose = poses[-1] + [0.01, 0.0, 0.0]
    S_next = np.column_stack([S[:, 1:], S[:, -1] + L_new @ (new_pose - poses[-1])])
    system.get_pose_input_port().FixValue(context, new_pose)
    advance_periodic(system, context)
    system.get_projected_window_input_port().FixValue(context, S_next.ravel(order="F"))
    L1 = system.get_interaction_matrix_output_port().Eval(context).reshape(k, n, order="F")
    np.testing.assert_allclose(L1 @ [0.01, 0, 0], L_new @ [0.01, 0, 0], rtol=1e-6)
    np.testing.assert_allclose(L1[:, 1:], L_TRUE[:, 1:], rtol=1e-6)


def test_too_few_samples_gives_zero_and_bad_config_is_refused():
    system = make_estimator()
    context = system.CreateDefaultContext()
    system.get_projected_window_input_port().FixValue(context, np.zeros(k * (M + 1)))
    np.testing.assert_array_equal(system.get_interaction_matrix_output_port().Eval(context), 0)
    for kwargs, message in (({"estimator": "kalman"}, "estimator method"),
                            ({"estimate": "both"}, "estimate must be"),
                            ({"tikhonov": -1}, "tikhonov"), ({"broyden_gain": 2.0}, "beta"),
                            ({"tikhonov": float("nan")}, "finite"),
                            ({"object_length": 0.0}, "object length")):
        with pytest.raises(ValueError, match=message):
            make_estimator(**kwargs)
    system.get_pose_input_port().FixValue(context, [np.nan, 0, 0])
    with pytest.raises(ValueError, match="NaN"):
        advance_periodic(system, context)
