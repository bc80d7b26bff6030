import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from systems.contour_window import check_contour
from systems.pca_feature import (
    PcaFeature,
    explained_variance,
    pca_subspace,
    project,
    window_noise,
)
from systems.servo_config import ServoConfig
from tests.conftest import advance_periodic

K, M, k = 50, 5, 3


def random_window(seed=0, rank=None):
    rng = np.random.default_rng(seed)
    base = rng.uniform(0, 640, size=2 * K)
    if rank is None:
        return base[:, None] + rng.normal(scale=5.0, size=(2 * K, M + 1))
    directions = rng.normal(size=(2 * K, rank))
    return base[:, None] + directions @ rng.normal(scale=5.0, size=(rank, M + 1))


def test_pca_matches_eigendecomposition_of_covariance():
    window = random_window()
    subspace = pca_subspace(window)
    centered = window - window.mean(axis=1, keepdims=True)
    eigenvalues, eigenvectors = np.linalg.eigh(centered @ centered.T)  # C of eq. (4)
    order = np.argsort(eigenvalues)[::-1]
    eigenvalues, eigenvectors = eigenvalues[order], eigenvectors[:, order]
    np.testing.assert_allclose(subspace.mean, window.mean(axis=1))
    np.testing.assert_allclose(subspace.eigenvalues[:M + 1], eigenvalues[:M + 1],
                               rtol=1e-9, atol=1e-6)
    # Eigenvectors agree up to sign; the basis is orthonormal.
    dots = np.abs(np.sum(subspace.basis[:, :M] * eigenvectors[:, :M], axis=0))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)
    # Thin: the M directions the centred window spans, orthonormal; zero beyond its rank.
    np.testing.assert_allclose(subspace.basis[:, :M].T @ subspace.basis[:, :M], np.eye(M),
                               atol=1e-10)
    np.testing.assert_array_equal(subspace.basis[:, M:], 0.0)
    full = pca_subspace(window, full=True)  # the literal 2K x 2K basis: the same first M
    np.testing.assert_allclose(full.basis.T @ full.basis, np.eye(2 * K), atol=1e-10)
    np.testing.assert_allclose(full.basis[:, :M], subspace.basis[:, :M], atol=1e-9)
    # Feature of eq. (5) is the projection on the first k eigenvectors.
    s = project(subspace, window[:, -1], k)
    reference = eigenvectors[:, :k].T @ (window[:, -1] - window.mean(axis=1))
    np.testing.assert_allclose(np.abs(s), np.abs(reference), rtol=1e-9)


def test_sign_convention_is_deterministic_and_largest_entry_positive():
    window = random_window(3)
    a, b = pca_subspace(window), pca_subspace(-window + 2 * window.mean())
    pivots = np.argmax(np.abs(a.basis), axis=0)
    assert np.all(a.basis[pivots[:M], np.arange(M)] > 0)  # the M columns of the span
    # A mirrored data set has the same subspace; the fixed sign makes the bases equal.
    np.testing.assert_allclose(a.basis[:, :M], b.basis[:, :M], atol=1e-9)


def test_explained_variance():
    rank2 = pca_subspace(random_window(1, rank=2))
    assert explained_variance(rank2.eigenvalues, 2) == pytest.approx(1.0)
    assert explained_variance(rank2.eigenvalues, 1) < 1.0
    assert explained_variance(np.zeros(4), 2) == 0.0
    general = pca_subspace(random_window(2))
    ev = [explained_variance(general.eigenvalues, j) for j in range(1, 2 * K + 1)]
    assert np.all(np.diff(ev) >= -1e-15) and ev[-1] == pytest.approx(1.0)


def test_pca_rejects_bad_windows():
    with pytest.raises(ValueError, match="NaN"):
        pca_subspace(np.full((4, 3), np.nan))
    with pytest.raises(ValueError, match="2K x m"):
        pca_subspace(np.zeros(4))


def test_system_outputs_match_pure_pca_on_the_receding_window():
    system = PcaFeature(ServoConfig(num_samples=K, window_size=M, num_features=k))
    context = system.CreateDefaultContext()
    contours = random_window(4).T
    extra = random_window(5)[:, 0]
    for contour in list(contours) + [extra]:
        system.get_contour_input_port().FixValue(context, contour)
        advance_periodic(system, context)
    # Window holds the M+1 latest contours: the first one has been dropped.
    expected_window = np.column_stack(list(contours[1:]) + [extra])
    np.testing.assert_allclose(system.window(context), expected_window)
    subspace = pca_subspace(expected_window)
    np.testing.assert_allclose(system.get_feature_output_port().Eval(context),
                               project(subspace, extra, k))
    S = system.get_projected_window_output_port().Eval(context).reshape(k, M + 1, order="F")
    np.testing.assert_allclose(S, project(subspace, expected_window, k))
    U = system.get_window_basis_output_port().Eval(context).reshape(2 * K, M + 1, order="F")
    np.testing.assert_allclose(U, subspace.basis)
    np.testing.assert_allclose(system.get_mean_contour_output_port().Eval(context),
                               expected_window.mean(axis=1))
    np.testing.assert_allclose(system.get_latest_contour_output_port().Eval(context), extra)
    ev = system.get_explained_variance_output_port().Eval(context)
    assert ev[-1] == pytest.approx(explained_variance(subspace.eigenvalues, k))
    assert system.get_window_count_output_port().Eval(context)[0] == M + 1
    assert system.get_window_noise_output_port().Eval(context)[0] == pytest.approx(
        window_noise(subspace.eigenvalues, k, 2 * K, M + 1))


def test_the_window_noise_estimates_white_contour_noise():
    """Contours that move in k dimensions plus white noise of sigma px per coordinate:
    the energy outside the k-dimensional subspace per degree of freedom left there is
    sigma^2 in expectation (measured over 300 windows: within 2 %); clean contours show
    none; a window of k + 1 contours has nothing outside the subspace yet (NaN)."""
    rng = np.random.default_rng(1)
    sigma = 2.0
    estimates = []
    for _ in range(300):
        motions = rng.normal(scale=0.02, size=(k, M + 1))
        clean = 300.0 + rng.normal(scale=300.0, size=(2 * K, k)) @ motions
        noisy = clean + rng.normal(scale=sigma, size=clean.shape)
        estimates.append(window_noise(pca_subspace(noisy).eigenvalues, k, 2 * K, M + 1))
    assert np.mean(estimates) / sigma == pytest.approx(1.0, abs=0.02)
    assert window_noise(pca_subspace(clean).eigenvalues, k, 2 * K, M + 1) < 1e-9
    assert np.isnan(window_noise(pca_subspace(noisy[:, :k + 1]).eigenvalues, k, 2 * K, k + 1))


def test_outputs_while_the_window_fills():
    system = PcaFeature(ServoConfig(num_samples=K, window_size=M, num_features=k))
    context = system.CreateDefaultContext()
    assert np.all(np.isnan(system.get_latest_contour_output_port().Eval(context)))
    np.testing.assert_array_equal(system.get_feature_output_port().Eval(context), np.zeros(k))
    contours = random_window(6).T[:2]
    for contour in contours:
        system.get_contour_input_port().FixValue(context, contour)
        advance_periodic(system, context)
    S = system.get_projected_window_output_port().Eval(context).reshape(k, M + 1, order="F")
    np.testing.assert_array_equal(S[:, :M - 1], 0.0)  # unfilled columns
    np.testing.assert_allclose(S[:, -2:], project(pca_subspace(contours.T), contours.T, k))


def test_a_missing_contour_is_skipped_and_a_malformed_one_is_a_clear_error():
    system = PcaFeature(ServoConfig(num_samples=K, window_size=M))
    context = system.CreateDefaultContext()
    good = random_window(8)[:, 0]
    system.get_contour_input_port().FixValue(context, good)
    advance_periodic(system, context)
    assert system.get_contour_valid_output_port().Eval(context)[0] == 1.0
    lost = np.full(2 * K, np.nan)  # what a sensor sends when it sees no contour
    system.get_contour_input_port().FixValue(context, lost)
    advance_periodic(system, context)
    assert system.get_contour_valid_output_port().Eval(context)[0] == 0.0
    assert system.window_count(context) == 1  # the window is kept as it was
    np.testing.assert_array_equal(system.get_latest_contour_output_port().Eval(context), good)
    with pytest.raises(ValueError, match="2K = 100 entries"):
        check_contour(np.zeros(7), K)


def test_short_simulation_samples_at_the_servo_period():
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.arange(2.0 * K)))
    pca = builder.AddSystem(PcaFeature(ServoConfig(num_samples=K, window_size=M, period=0.1)))
    builder.Connect(source.get_output_port(), pca.get_contour_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.25)  # samples at t = 0, 0.1, 0.2
    context = pca.GetMyContextFromRoot(simulator.get_context())
    assert pca.window_count(context) == 3
    # Identical contours: no variance, zero features, and clones are independent.
    np.testing.assert_allclose(pca.get_feature_output_port().Eval(context), 0.0, atol=1e-9)
    clone = simulator.get_context().Clone()
    simulator.AdvanceTo(0.55)
    assert pca.window_count(pca.GetMyContextFromRoot(clone)) == 3
    assert pca.window_count(context) == M + 1
