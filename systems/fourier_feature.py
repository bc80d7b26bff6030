"""Fourier-coefficient feature: the ``fourier`` baseline (paper Sect. 5).

The shape-servoing baseline of Navarro-Alarcon & Liu (2017, T-RO) and Zhu et al.
(2018, dual-arm cable manipulation): each image coordinate of the contour is
approximated by a truncated Fourier series of a curve parameter rho,

    u(rho) ~ a_0 + sum_{j=1..N} (a_j cos(j rho) + b_j sin(j rho)),   v(rho) likewise,

and the feature is the 2 (2N + 1) coefficients, fitted by least squares to the K
ordered samples. With the first order (N = 1) the paper compares against, that is
6 features, twice our k = 3. The parameterisation differs for closed and open
contours (those papers treat them separately; the curve parameters below are our
reading, written out so that they can be checked and changed):

* closed contours: one period around the loop, rho_k = 2 pi k / K;
* open contours (a cable, from its clamped tip to the gripper): half a period,
  rho_k = pi k / (K - 1) in [0, pi], i.e. the curve is the half-period of the even
  (back-and-forth) extension, which a low order represents without the jump a
  full period would put between the two ends.

Unlike PCA the feature is a fixed function of one contour; the interaction matrix
between it and the end-effector motion is estimated online from the same window
of the M+1 latest contours (``InteractionMatrixEstimator``, direct estimate).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector

from systems.contour_window import ContourWindow
from systems.servo_config import ServoConfig


def fourier_parameters(num_samples: int, closed: bool) -> np.ndarray:
    """The curve parameter rho_k of each of the K samples."""
    if num_samples < 2:
        raise ValueError(f"a Fourier fit needs K >= 2 samples, got {num_samples}")
    if closed:
        return 2.0 * np.pi * np.arange(num_samples) / num_samples
    return np.pi * np.arange(num_samples) / (num_samples - 1)


def fourier_regressor(rho: np.ndarray, order: int) -> np.ndarray:
    """The K x (2N + 1) matrix [1, cos(rho), sin(rho), ..., cos(N rho), sin(N rho)]."""
    if order < 1:
        raise ValueError(f"the Fourier order N must be >= 1, got {order}")
    columns = [np.ones_like(rho)]
    for j in range(1, order + 1):
        columns += [np.cos(j * rho), np.sin(j * rho)]
    return np.column_stack(columns)


def fourier_coefficients(contour: np.ndarray, closed: bool, order: int = 1) -> np.ndarray:
    """Feature s = [a_0, a_1, b_1, ... (u), a_0, a_1, b_1, ... (v)] of c = [u1, v1, ...]."""
    points = np.asarray(contour, dtype=float).reshape(-1, 2)
    if 2 * order + 1 > len(points):
        raise ValueError(f"order {order} needs at least {2 * order + 1} contour samples")
    G = fourier_regressor(fourier_parameters(len(points), closed), order)
    coefficients, *_ = np.linalg.lstsq(G, points, rcond=None)
    return coefficients.T.ravel()


def fourier_reconstruction(coefficients: np.ndarray, num_samples: int, closed: bool,
                           order: int = 1) -> np.ndarray:
    """The contour c (2K,) the series with ``coefficients`` gives at the K samples."""
    G = fourier_regressor(fourier_parameters(num_samples, closed), order)
    return (G @ np.asarray(coefficients, dtype=float).reshape(2, -1).T).ravel()


class FourierFeature(ContourWindow):
    """Fourier coefficients of the latest contour, of the target, and of the window.

    .. pydrake_system::

        name: FourierFeature
        input_ports:
        - contour
        - target_contour
        output_ports:
        - feature
        - target_feature
        - feature_window
        - latest_contour
        - window_count
        - contour_valid

    ``feature`` s_i (2 (2N+1)) of the latest sampled contour, ``target_feature`` s*
    of ``target_contour`` (direct feedthrough from it only), ``feature_window``
    [s_{i-M} ... s_i] (2 (2N+1) x (M+1), column-major, oldest first, unfilled
    columns zero) for the interaction matrix estimator. The window of contours is
    sampled every ``period`` like ``PcaFeature``'s (NaN contours skipped).
    """

    def __init__(self, config: ServoConfig, closed: bool):
        config = config.validated_copy()
        num_samples, window_size, order = (config.num_samples, config.window_size,
                                           config.fourier_order)
        super().__init__(num_samples, window_size, config.period)
        fourier_regressor(np.zeros(1), order)  # validates the order
        if 2 * order + 1 > num_samples:
            raise ValueError(f"order {order} needs at least {2 * order + 1} contour samples")
        self._closed, self._order = closed, order
        self._n_features = 2 * (2 * order + 1)
        self._target_port = self.DeclareVectorInputPort("target_contour", 2 * num_samples)
        self._feature_port = self.DeclareVectorOutputPort(
            "feature", self._n_features, self._calc_feature, self._window_tickets)
        self._target_feature_port = self.DeclareVectorOutputPort(
            "target_feature", self._n_features, self._calc_target_feature,
            {self._target_port.ticket()})
        self._window_port = self.DeclareVectorOutputPort(
            "feature_window", self._n_features * (window_size + 1), self._calc_window,
            self._window_tickets)

    @property
    def num_features(self) -> int:
        return self._n_features

    def get_target_contour_input_port(self):
        return self._target_port

    def get_feature_output_port(self):
        return self._feature_port

    def get_target_feature_output_port(self):
        return self._target_feature_port

    def get_feature_window_output_port(self):
        return self._window_port

    def _features(self, contours: np.ndarray) -> np.ndarray:
        """Coefficients of each column of a 2K x m window (n_features x m)."""
        S = np.zeros((self._n_features, contours.shape[1]))
        for j, contour in enumerate(contours.T):
            S[:, j] = fourier_coefficients(contour, self._closed, self._order)
        return S

    def _calc_feature(self, context, output: BasicVector):
        window = self.window(context)
        output.SetFromVector(self._features(window[:, -1:]).ravel() if window.shape[1]
                             else np.zeros(self._n_features))

    def _calc_target_feature(self, context, output: BasicVector):
        target = np.asarray(self._target_port.Eval(context), dtype=float)
        if not np.all(np.isfinite(target)):
            raise ValueError("the target contour must be 2K finite pixel coordinates")
        output.SetFromVector(fourier_coefficients(target, self._closed, self._order))

    def _calc_window(self, context, output: BasicVector):
        S = np.zeros((self._n_features, self._M + 1))
        window = self.window(context)
        if window.shape[1]:
            S[:, self._M + 1 - window.shape[1]:] = self._features(window)
        output.SetFromVector(S.ravel(order="F"))
