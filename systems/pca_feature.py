"""PCA feature of a receding window of contours (paper Sect. 4.1 and 4.4).

At servo iteration i the window ``Gamma_i = [c_{i-M} ... c_i]`` holds the M+1
latest contours (eq. 12). Its mean ``c_bar_i`` and the eigenvectors ``U_i`` of
``C = Gamma_bar Gamma_bar^T`` (eqs. 3-4) give the feature
``s_i = U_i(k)^T (c_i - c_bar_i)`` (eq. 5), the projected window
``S_i = U_i(k)^T Gamma_bar_i`` (eq. 13) and the explained variance
``Upsilon(k)`` (eq. 6).

Choices where the paper leaves room (documented and tested):

* ``U_i`` is computed as the left singular vectors of ``Gamma_bar_i`` itself
  (same eigenvectors as an SVD of C, far cheaper), and *thin*: the M+1 columns
  the window spans (2K x (M+1)), O(K). Algorithm 1 projects onto all 2K
  directions, but beyond the window's span only the error's energy matters for
  its default (L2) Psi, and that is the residual norm (closed form,
  ``systems.local_target.local_target``). The paper's L1 Psi depends on the
  null-space basis itself: with ``local_target_norm: l1`` the basis is full
  (2K x 2K, ``pca_subspace(..., full=True)``), the literal computation.
* Eigenvectors have an arbitrary sign. We fix it deterministically: in every
  column, the entry of largest magnitude is made positive. Nothing in the
  receding-horizon method depends on this (all quantities of one iteration use
  the same basis), but it makes features reproducible and less jumpy.
* The directions beyond the window's rank span the null space of the data; their
  basis (the full one, L1 only) is whatever LAPACK returns (deterministic for given
  data).
* While the window is still filling (initialisation), the PCA uses the contours
  sampled so far; unfilled columns of ``S_i`` are zero.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import BasicVector
from scipy.linalg.lapack import dgesdd

from systems._framework import object_cache_producer
from systems.contour_window import ContourWindow
from systems.servo_config import ServoConfig

_EPS = float(np.finfo(float).eps)


class Subspace(NamedTuple):  # a tuple: the servo makes one per frame
    """Result of the PCA of one window: mean contour, basis, eigenvalues."""

    mean: np.ndarray  # (2K,) c_bar
    basis: np.ndarray  # (2K, m) thin (or (2K, 2K) full) U, by decreasing eigenvalue
    eigenvalues: np.ndarray  # sigma_j of eq. (6) per column of U, decreasing, >= 0


def pca_subspace(window: np.ndarray, full: bool = False) -> Subspace:
    """PCA of a window of contours ``Gamma`` (2K x m, one contour per column): the thin
    basis (min(2K, m) columns; zero beyond the window's rank, where a singular vector is
    round-off: the centred window has rank <= m - 1), or the full 2K x 2K one (``full``:
    the literal paper)."""
    window = np.asarray(window, dtype=float)
    if window.ndim != 2 or window.shape[1] < 1:
        raise ValueError(f"the window must be a 2K x m matrix with m >= 1, got {window.shape}")
    if not np.isfinite(window.sum()):  # a NaN or an infinity anywhere makes the sum so
        raise ValueError("the contour window contains NaN or infinite values")
    m = window.shape[1]
    mean = window @ np.full(m, 1.0 / m)
    centered = window - mean[:, None]
    # LAPACK's divide-and-conquer SVD (numpy's) called directly: half numpy's overhead.
    basis, singular_values, _, info = dgesdd(centered, compute_uv=1, full_matrices=int(full))
    if info != 0:  # did not converge (never seen): numpy's error path
        basis, singular_values, _ = np.linalg.svd(centered, full_matrices=full)
    eigenvalues = np.zeros(basis.shape[1])
    eigenvalues[: singular_values.size] = singular_values**2
    if not full:  # beyond the window's rank a column is round-off noise: zero it
        tolerance = singular_values[0] * max(centered.shape) * _EPS
        basis[:, singular_values <= tolerance] = 0.0
    # Deterministic sign: the largest-magnitude entry of each column is positive.
    basis *= np.copysign(1.0, basis[np.abs(basis).argmax(axis=0), np.arange(basis.shape[1])])
    return Subspace(mean, basis, eigenvalues)


def explained_variance(eigenvalues: np.ndarray, k: int) -> float:
    """Upsilon(k) of eq. (6); 0 when the window holds no variance at all."""
    total = float(np.sum(eigenvalues))
    if total <= 0.0:
        return 0.0
    return float(np.sum(eigenvalues[:k]) / total)


def window_noise(eigenvalues: np.ndarray, k: int, num_coordinates: int, count: int) -> float:
    """The contour noise the window shows, px per coordinate: the energy outside its
    k-dimensional feature subspace, sum_{j > k} sigma_j, per degree of freedom left there,
    (m - 1 - k)(2K - k) for m = ``count`` contours of 2K = ``num_coordinates``
    coordinates. For white noise of sigma px on contours that move in k dimensions its
    expectation is sigma^2 under the root (an estimate of sigma); nonlinearity adds to
    it (on clean contours it is small, round-off included). NaN while the window has no
    more than k + 1 contours (nothing outside the subspace yet)."""
    freedom = (count - 1 - k) * (num_coordinates - k)
    if freedom <= 0:
        return float("nan")
    return float(np.sqrt(max(float(np.sum(eigenvalues[k:])), 0.0) / freedom))


def project(subspace: Subspace, contours: np.ndarray, k: int) -> np.ndarray:
    """Features ``U(k)^T (c - c_bar)`` of one contour (2K,) or of columns (2K, m); zero
    beyond the basis' columns (a window of fewer than k + 1 contours)."""
    centered = contours - (subspace.mean if contours.ndim == 1 else subspace.mean[:, None])
    features = subspace.basis[:, :k].T @ centered
    if features.shape[0] < k:
        features = np.concatenate([features, np.zeros((k - features.shape[0],
                                                        *features.shape[1:]))])
    return features


class PcaFeature(ContourWindow):
    """Receding-window PCA feature s_i of the sampled contour.

    .. pydrake_system::

        name: PcaFeature
        input_ports:
        - contour
        output_ports:
        - feature
        - projected_window
        - window_basis
        - mean_contour
        - latest_contour
        - explained_variance
        - window_noise
        - window_count
        - contour_valid

    Parameters (``ServoConfig``): K ``num_samples``, M ``window_size``, k
    ``num_features`` and the servo ``period``.

    Every ``period`` seconds (at t = i * period) the contour input is appended
    to the window of the M+1 latest contours, kept in the Context's discrete
    state. All outputs depend only on that state (no direct feedthrough), so
    they hold the PCA of ``Gamma_i`` for the whole servo period after sample i.

    Outputs: ``feature`` s_i (k); ``projected_window`` S_i (k x (M+1),
    column-major, oldest column first); ``window_basis`` U_i (2K x (M+1) thin, or
    2K x 2K with the L1 Psi, column-major; zero columns while the window fills);
    ``mean_contour`` c_bar_i (2K); ``latest_contour`` c_i (2K, NaN before the
    first sample);
    ``explained_variance`` [Upsilon(1), ..., Upsilon(k)]; ``window_noise`` the
    contour noise the window shows outside the k-dimensional subspace (px per
    coordinate, NaN until the window holds k + 2 contours: ``window_noise``; the
    adaptive step policy's noise level); ``window_count``
    number of contours in the window (0 ... M+1); ``contour_valid`` 1 if the last
    sampled contour was usable and entered the window, 0 if it was skipped (a
    sensor reports "no contour" with NaN coordinates; the window is then kept).
    """

    def __init__(self, config: ServoConfig):
        config = config.validated_copy()
        super().__init__(config.num_samples, config.window_size, config.period,
                         config.coordinates_per_sample)
        num_features = self._k = config.num_features
        n_coords, n_cols = config.contour_size, config.window_size + 1
        self._full = config.local_target_norm == "l1"
        self._basis_columns = n_coords if self._full else min(n_coords, n_cols)
        state_tickets = self._window_tickets
        self._subspace_cache = self.DeclareCacheEntry(
            "window PCA", object_cache_producer(self._calc_subspace), state_tickets)
        cache_ticket = {self._subspace_cache.ticket()}
        self._feature_port = self.DeclareVectorOutputPort(
            "feature", num_features, self._calc_feature, cache_ticket | state_tickets)
        self._projected_window_port = self.DeclareVectorOutputPort(
            "projected_window", num_features * n_cols, self._calc_projected_window,
            cache_ticket | state_tickets)
        self._basis_port = self.DeclareVectorOutputPort(
            "window_basis", n_coords * self._basis_columns, self._calc_basis, cache_ticket)
        self._mean_port = self.DeclareVectorOutputPort(
            "mean_contour", n_coords, self._calc_mean, cache_ticket)
        self._explained_variance_port = self.DeclareVectorOutputPort(
            "explained_variance", num_features, self._calc_explained_variance, cache_ticket)
        self._noise_port = self.DeclareVectorOutputPort(
            "window_noise", 1, self._calc_window_noise, cache_ticket | state_tickets)

    # Port accessors (handles kept for diagram wiring).
    def get_feature_output_port(self):
        return self._feature_port

    def get_projected_window_output_port(self):
        return self._projected_window_port

    def get_window_basis_output_port(self):
        return self._basis_port

    def get_mean_contour_output_port(self):
        return self._mean_port

    def get_explained_variance_output_port(self):
        return self._explained_variance_port

    def get_window_noise_output_port(self):
        return self._noise_port

    # Context access.
    def subspace(self, context) -> Subspace:
        return self._subspace_cache.Eval(context)

    # Event and calc callbacks.
    def _calc_subspace(self, context, value):
        count = self.window_count(context)
        n, m = self._n, self._basis_columns
        if count == 0:
            value.set_value(Subspace(np.zeros(n), np.eye(n, m), np.zeros(m)))
            return
        found = pca_subspace(self.window(context), self._full)
        if found.basis.shape[1] < m:  # the window is still filling: zero columns
            basis, eigenvalues = np.zeros((n, m)), np.zeros(m)
            basis[:, :found.basis.shape[1]] = found.basis
            eigenvalues[:found.eigenvalues.size] = found.eigenvalues
            found = Subspace(found.mean, basis, eigenvalues)
        value.set_value(found)

    def _calc_feature(self, context, output: BasicVector):
        if self.window_count(context) == 0:
            output.SetFromVector(np.zeros(self._k))
            return
        latest = self.window(context)[:, -1]
        output.SetFromVector(project(self.subspace(context), latest, self._k))

    def _calc_projected_window(self, context, output: BasicVector):
        S = np.zeros((self._k, self._M + 1))
        count = self.window_count(context)
        if count > 0:
            S[:, self._M + 1 - count:] = project(self.subspace(context), self.window(context),
                                                 self._k)
        output.SetFromVector(S.ravel(order="F"))

    def _calc_basis(self, context, output: BasicVector):
        output.SetFromVector(self.subspace(context).basis.ravel(order="F"))

    def _calc_mean(self, context, output: BasicVector):
        output.SetFromVector(self.subspace(context).mean)

    def _calc_explained_variance(self, context, output: BasicVector):
        eigenvalues = self.subspace(context).eigenvalues
        output.SetFromVector([explained_variance(eigenvalues, j + 1) for j in range(self._k)])

    def _calc_window_noise(self, context, output: BasicVector):
        output.SetFromVector([window_noise(self.subspace(context).eigenvalues, self._k,
                                           self._n, self.window_count(context))])
