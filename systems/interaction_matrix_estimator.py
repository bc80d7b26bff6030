"""Online estimation of the interaction matrix L_i (paper Sect. 4.3, 4.4, 5).

Model: ``delta_s = L delta_r`` (eq. 7), ``L`` is k x n (features x DoF).
From the window of poses ``R_i = [r_{i-M} ... r_i]`` (kept here) and the
projected window ``S_i = [s_{i-M} ... s_i]`` (from the PCA feature, expressed in
the *current* basis U_i, recomputed every period) we form the consecutive
differences ``Delta_R_i`` (n x M) and ``Delta_S_i`` (k x M) and estimate

* ``direct``:  L_hat   = dS dR^T (dR dR^T + lambda I)^-1          eq. (intMatEst)
* ``inverse``: L_hat_+ = dR dS^T (dS dS^T + lambda I)^-1          eq. (intMatInvEst)

The other matrix of each pair is the Moore-Penrose pseudo-inverse, so both
output ports are always consistent with the chosen estimate, and the controller
uses ``interaction_matrix_inverse`` for either control law (eq. one-step-ctrl
uses pinv(L_hat), eq. one-step-ctrl-inv uses L_hat_+).

Index convention: the paper writes Delta_R_i = [dr_{i-M+1} ... dr_i], but dr_i is
the motion commanded *after* c_i is seen. The faithful reading pairs each column
of Delta_S_i (s_{j+1} - s_j, consecutive columns of S_i) with the motion that
produced it, r_{j+1} - r_j; this is what storing the poses gives.

Units. lambda is added to dR dR^T (or dS dS^T), so its effect depends on the
units of the motions: with metres, lambda = 0.01 m^2 dwarfs centimetre motions
and the direct estimate collapses. ``motion_scale`` (n,) divides every motion
before the estimate (the servo diagram passes the initialisation amplitudes,
5 % of the object length and 5 degrees), which makes lambda dimensionless and
the servo invariant to the user's choice of length and angle units. Outputs are
converted back to physical units. ``motion_scale = 1`` is the paper verbatim.

Broyden mode (Sect. 5, "Comparison with the Broyden update law"): once the
window is full for the first time, the estimate is initialised by the receding
horizon formula, then only updated by
``J_i = J_{i-1} + beta (dy - J_{i-1} dx) dx^T / (dx^T dx)`` with the latest
difference pair (dx, dy) = (dr, ds) for ``direct`` and (ds, dr) for
``inverse`` (the paper's formula has L_hat_i on both sides: a typo). The latest
ds is taken in the current basis, as the paper does; that is precisely why
Broyden degrades here (basis changes accumulate in the estimate).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem
from scipy.linalg.lapack import dposv

from systems._framework import object_cache_producer
from systems.servo_config import ServoConfig, ServoMethod

METHODS = ("receding_horizon", "broyden")
ESTIMATES = ("direct", "inverse")


def tikhonov_least_squares(dY: np.ndarray, dX: np.ndarray, tikhonov: float) -> np.ndarray:
    """The J minimising ||dY - J dX||^2 + lambda ||J||^2: dY dX^T (dX dX^T + lambda I)^-1.

    With ``tikhonov == 0`` the minimum-norm least-squares solution dY pinv(dX) is
    returned, which is the lambda -> 0 limit and is defined for rank-deficient dX.
    """
    if tikhonov < 0:
        raise ValueError(f"the Tikhonov factor must be >= 0, got {tikhonov}")
    if dX.shape[1] != dY.shape[1]:
        raise ValueError("dX and dY need the same number of columns (one per motion)")
    if dX.shape[1] == 0:
        return np.zeros((dY.shape[0], dX.shape[0]))
    if tikhonov == 0.0:
        return dY @ np.linalg.pinv(dX)
    gram = dX @ dX.T
    gram.flat[:: dX.shape[0] + 1] += tikhonov  # + lambda I
    # gram is symmetric positive definite: solve gram J^T = dX dY^T by Cholesky
    # (LAPACK called directly: numpy's solve costs five times more on 3 x 3).
    _, solution, info = dposv(gram, dX @ dY.T)
    if info != 0:  # not positive definite (NaN data): numpy's error path
        solution = np.linalg.solve(gram, dX @ dY.T)
    return solution.T


def estimate_interaction_matrix(dS: np.ndarray, dR: np.ndarray, tikhonov: float) -> np.ndarray:
    """L_hat (k x n) of eq. (intMatEst)."""
    return tikhonov_least_squares(dS, dR, tikhonov)


def estimate_inverse_interaction_matrix(dS: np.ndarray, dR: np.ndarray,
                                        tikhonov: float) -> np.ndarray:
    """L_hat_+ (n x k) of eq. (intMatInvEst)."""
    return tikhonov_least_squares(dR, dS, tikhonov)


def broyden_update(J: np.ndarray, dx: np.ndarray, dy: np.ndarray, gain: float) -> np.ndarray:
    """One Broyden step of J (dy ~ J dx); J unchanged when dx is (numerically) zero."""
    norm2 = float(dx @ dx)
    if norm2 <= 1e-300:
        return J
    return J + gain * np.outer(dy - J @ dx, dx) / norm2


class InteractionMatrixEstimator(LeafSystem):
    """Receding-horizon (or Broyden) estimate of the interaction matrix L_i.

    .. pydrake_system::

        name: InteractionMatrixEstimator
        input_ports:
        - projected_window
        - pose
        - contour
        output_ports:
        - interaction_matrix
        - interaction_matrix_inverse

    ``projected_window`` is S_i from ``PcaFeature`` (k x (M+1), column-major,
    oldest first). ``pose`` is the end-effector pose r (planar, 3; or spatial, 7:
    position and unit quaternion), commanded or measured; it is appended to the pose
    window every ``period`` at the same instants the PCA feature samples the contour,
    so the two windows stay paired.
    ``contour`` (optional) is the same contour the PCA feature samples: when it
    is NaN (no contour this frame) both skip the instant.
    Outputs are L_hat (k x n) and L_hat_+ (n x k), column-major, recomputed from
    the current S_i each period (direct feedthrough from ``projected_window``
    only). With fewer than two samples both are zero. The motions are the pose space's
    differences of consecutive poses (n = m: planar r_{j+1} - r_j; spatial the
    world-frame twist from r_j to r_{j+1}).
    """

    def __init__(self, config: ServoConfig, method: ServoMethod, num_features: int,
                 object_length: float):
        """``config``: M ``window_size``, lambda ``tikhonov``, beta ``broyden_gain``,
        ``pseudo_inverse_rcond``, ``normalize_motions`` and the ``period``; ``method``:
        receding horizon or Broyden, direct or inverse estimate; ``num_features``: k of
        the feature stage; ``object_length`` scales the motions (the initial motion
        amplitudes, ``ServoConfig.motion_amplitudes``) when ``normalize_motions``. The
        config's ``motion_dimension`` picks the poses (planar or spatial) and m."""
        super().__init__()
        config = config.validated_copy()
        if method.estimator not in METHODS:
            raise ValueError(f"estimator method must be one of {METHODS}, got "
                             f"{method.estimator!r}")
        if method.estimate not in ESTIMATES:
            raise ValueError(f"estimate must be one of {ESTIMATES}, got {method.estimate!r}")
        if num_features < 1:
            raise ValueError(f"the estimator needs k >= 1 features, got {num_features}")
        pose_space = config.pose_space
        num_dof, window_size = pose_space.dimension, config.window_size
        scale = config.motion_amplitudes(object_length) if config.normalize_motions \
            else np.ones(num_dof)
        self._space, pose_size = pose_space, pose_space.size
        # Only the commanded DoFs (``ServoConfig.dofs``) are estimated; the matrices the
        # ports give have zero columns (direct) or rows (inverse) for the others.
        self._mask = config.dof_mask
        self._scale, self._rcond = scale[self._mask], config.pseudo_inverse_rcond
        self._k, self._n, self._M = num_features, int(self._mask.sum()), window_size
        self._method, self._estimate = method.estimator, method.estimate
        self._tikhonov, self._gain = config.tikhonov, config.broyden_gain
        num_contour_coordinates, period = config.contour_size, config.period
        n_cols = window_size + 1

        self._projected_window_port = self.DeclareVectorInputPort(
            "projected_window", num_features * n_cols)
        self._pose_port = self.DeclareVectorInputPort("pose", pose_size)
        # Sampled with the pose only to know whether the PCA feature keeps this instant.
        self._contour_port = self.DeclareVectorInputPort("contour", num_contour_coordinates)
        self._poses_state = self.DeclareDiscreteState(pose_size * n_cols)
        self._count_state = self.DeclareDiscreteState(1)
        # Broyden memory: the estimated matrix (direct k x n or inverse n x k) and
        # whether it has been initialised.
        self._broyden_state = self.DeclareDiscreteState(num_features * self._n)
        self._broyden_ready_state = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._sample)

        tickets = {self.discrete_state_ticket(s) for s in (
            self._poses_state, self._count_state, self._broyden_state,
            self._broyden_ready_state)}
        tickets.add(self._projected_window_port.ticket())
        # The estimated matrix (L_hat or L_hat_+, scaled units); each port converts it
        # (the other one's pseudo-inverse only when that port is evaluated).
        self._estimate_cache = self.DeclareCacheEntry(
            "interaction matrix estimate", object_cache_producer(self._calc_estimate), tickets)
        cache = {self._estimate_cache.ticket()}
        self._matrix_port = self.DeclareVectorOutputPort(
            "interaction_matrix", num_features * num_dof,
            lambda c, o: o.SetFromVector(self._matrix(c, "direct").ravel(order="F")), cache)
        self._inverse_port = self.DeclareVectorOutputPort(
            "interaction_matrix_inverse", num_features * num_dof,
            lambda c, o: o.SetFromVector(self._matrix(c, "inverse").ravel(order="F")), cache)

    def get_projected_window_input_port(self):
        return self._projected_window_port

    def get_pose_input_port(self):
        return self._pose_port

    def get_contour_input_port(self):
        return self._contour_port

    def get_interaction_matrix_output_port(self):
        return self._matrix_port

    def get_interaction_matrix_inverse_output_port(self):
        return self._inverse_port

    def _matrix(self, context, which: str) -> np.ndarray:
        """L_hat (``which`` "direct", k x m) or L_hat_+ ("inverse", m x k) for this
        context, in physical motion units (dr = scale * dr_normalised); zero for the DoFs
        the servo does not command."""
        J = self._estimate_cache.Eval(context)
        if which != self._estimate:
            J = np.linalg.pinv(J, rcond=self._rcond)
        if which == "direct":
            full = np.zeros((self._k, self._mask.size))
            full[:, self._mask] = J / self._scale[None, :]
        else:
            full = np.zeros((self._mask.size, self._k))
            full[self._mask] = J * self._scale[:, None]
        return full

    def pose_window(self, context) -> np.ndarray:
        """The filled part of R_i (pose size x count), oldest first."""
        count = int(context.get_discrete_state(self._count_state).get_value()[0])
        flat = context.get_discrete_state(self._poses_state).get_value()
        return flat.reshape(self._M + 1, self._space.size).T[:, self._M + 1 - count:]

    def _differences(self, context) -> tuple[np.ndarray, np.ndarray]:
        R = self.pose_window(context)
        count = R.shape[1]
        S = np.asarray(self._projected_window_port.Eval(context)).reshape(
            self._k, self._M + 1, order="F")[:, self._M + 1 - count:]
        return S[:, 1:] - S[:, :-1], \
            self._space.differences(R)[self._mask] / self._scale[:, None]

    def _receding_horizon(self, dS, dR) -> np.ndarray:
        """The chosen estimate (direct L_hat or inverse L_hat_+) from the window."""
        if self._estimate == "direct":
            return estimate_interaction_matrix(dS, dR, self._tikhonov)
        return estimate_inverse_interaction_matrix(dS, dR, self._tikhonov)

    def _calc_estimate(self, context, value):
        dS, dR = self._differences(context)
        shape = (self._k, self._n) if self._estimate == "direct" else (self._n, self._k)
        ready = context.get_discrete_state(self._broyden_ready_state).get_value()[0] > 0.5
        if self._method == "broyden" and ready and dS.shape[1] > 0:
            previous = context.get_discrete_state(self._broyden_state).get_value().reshape(
                shape, order="F")
            dx, dy = (dR[:, -1], dS[:, -1]) if self._estimate == "direct" else (
                dS[:, -1], dR[:, -1])
            J = broyden_update(previous, dx, dy, self._gain)
        else:
            J = self._receding_horizon(dS, dR)
        value.set_value(J)

    def _sample(self, context, discrete_state):
        if self._contour_port.HasValue(context) and not np.all(
                np.isfinite(self._contour_port.Eval(context))):
            return  # no contour this frame: the PCA window skips it, so does the pose window
        pose = np.asarray(self._pose_port.Eval(context), dtype=float)
        if not np.all(np.isfinite(pose)):
            raise ValueError("the end-effector pose input of the estimator is NaN or infinite")
        count = int(context.get_discrete_state(self._count_state).get_value()[0])
        if self._method == "broyden":
            # Latch the estimate of the period that ends now; it becomes J_{i-1}.
            J = self._estimate_cache.Eval(context)
            discrete_state.get_mutable_vector(self._broyden_state).SetFromVector(
                J.ravel(order="F"))
            if count == self._M + 1:
                discrete_state.get_mutable_vector(self._broyden_ready_state).SetFromVector([1.0])
        rows = context.get_discrete_state(self._poses_state).get_value().reshape(
            self._M + 1, self._space.size)
        discrete_state.get_mutable_vector(self._poses_state).SetFromVector(
            np.vstack([rows[1:], pose[None, :]]).ravel())
        discrete_state.get_mutable_vector(self._count_state).SetFromVector(
            [min(count + 1, self._M + 1)])

