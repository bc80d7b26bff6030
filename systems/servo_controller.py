"""Servo controller: local target, one-step control law, initialisation, termination.

Paper Sect. 4.2 (local target, Algorithm 1), 4.4 (control laws eqs.
one-step-ctrl / one-step-ctrl-inv), Sect. 5 (ASE, eq. ASE) and the Experiments'
initialisation and termination rules.

At servo iteration i the controller commands the planar pose
``r_{i+1} = r_i + delta_r_i`` with

* initialisation (i < M): ``delta_r_i`` is the i-th of M seeded random motions,
  uniform in [-a_t, a_t]^2 x [-a_theta, a_theta] (paper: 5 % of the object
  length and 5 degrees);
* servoing: ``delta_r_i = -alpha G_i (s_i - s*_i)`` where ``G_i`` is the
  estimator's ``interaction_matrix_inverse`` (pinv(L_hat_i) for eq.
  one-step-ctrl, L_hat_+_i for eq. one-step-ctrl-inv) and ``s*_i`` the local
  target of Algorithm 1;
* every servo motion is scaled down, if needed, to at most
  ``motion_limit_factor`` times the initialisation amplitudes per iteration
  (a safety net, not in the paper; the status says MOTION_LIMITED);
* every command is clamped into the robot's ``workspace`` (a box of planar poses and,
  for a cable, the disc its held tip can reach: ``PlanarWorkspace``; status
  WORKSPACE_LIMITED), so the pose window holds poses the robot can reach;
* after termination it holds the pose (``hold_on_convergence``) or keeps servoing;
  the status stays CONVERGED. ``termination: paper`` is the paper's rule
  (ASE_{i-1} < threshold and ASE_i >= ASE_{i-1}); ``robust`` (the default) the same
  rule on the median of the last h frames, confirmed by ASE_i < threshold
  (``robust_termination_met``), behind the frame gate (``systems.frame_gate``);
* after ``lost_frames`` frames in a row without a usable contour: LOST (the run
  ends); when the stall detector fires, up to ``recoveries`` times a fresh burst of
  M random motions (RECOVERING) rebuilds the window before it is STALLED.

Reading of Algorithm 1 (the paper writes ``s^p = U_i c*_i``): we use
``s^p = U_i^T (c*_i - c_bar_i)``, consistent with eqs. (5) and (s_S), so that
its first k entries are exactly ``s*_i``. The ratio Psi is, by default, the
share of squared projections (``psi_norm="l2"``); the paper's L1 ratio
(``"l1"``) depends on the (arbitrary) basis the PCA returns for the null space of
the window, and measured here it makes the local target collapse onto the current
contour for the cable (README). The loop stops at the first eta with
Psi_eta >= epsilon or Psi_eta < Psi_{eta-1}; since Psi may also rise forever
towards a limit below epsilon, it is capped at ``eta_max`` (then eta_max is
used, i.e. the target closest to the current contour that was tried).

ASE (eq. ASE) is ``||c_i - c*||_2 / 2K``: the 2-norm over all 2K coordinates
divided by 2K, so an ASE of 1 px is an RMS error of sqrt(2K) px per coordinate.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex

from systems._framework import object_cache_producer
from systems.contour_window import average_sample_error
from systems.frame_gate import FrameVerdict
from systems.servo_config import PSI_NORMS, ServoConfig, ServoMethod


class ServoStatus(enum.IntEnum):
    """Phase of the servo, as output on the ``status`` port (a float code)."""

    INITIALISING = 0
    SERVOING = 1
    CONVERGED = 2
    #: servoing, but the last motion was scaled down to the per-iteration motion limit
    MOTION_LIMITED = 3
    #: servoing, but the command was clamped into the robot's workspace box
    WORKSPACE_LIMITED = 4
    #: no usable contour this frame (object lost, contour rejected): holding the pose
    HOLDING = 5
    #: the best ASE has not improved by ``stall_tolerance`` for ``stall_iterations``
    #: iterations (and every recovery is spent): holding the pose (the run ends)
    STALLED = 6
    #: no usable contour for ``lost_frames`` frames in a row: holding (the run ends)
    LOST = 7
    #: the stall detector fired: a fresh burst of M random motions rebuilds the window
    RECOVERING = 8


def stall_met(iteration: int, best_iteration: int, window_size: int,
              stall_iterations: int) -> bool:
    """No improvement for ``stall_iterations`` iterations since the best one (or since
    the initialisation ended, whichever is later); 0 disables."""
    return bool(stall_iterations and
                iteration - max(best_iteration, window_size) >= stall_iterations)


def termination_met(previous_ase: float, ase: float, threshold: float = 1.0) -> bool:
    """Paper's termination at iteration i+1: ASE_i < threshold and ASE_{i+1} >= ASE_i."""
    return bool(previous_ase < threshold and ase >= previous_ase)


def robust_termination_met(history: np.ndarray, ase: float, threshold: float = 1.0) -> bool:
    """The paper's rule on medians, confirmed: with ``history`` the h previous servo
    frames' ASE (oldest first), m_prev = median(history), m = median(history[1:] + ASE_i);
    met when m_prev < threshold, m >= m_prev and ASE_i < threshold itself. One frame
    cannot meet it alone: a single low or repeated value moves a median of 3 by nothing
    or by its neighbour's value, and a glitch above the threshold fails the confirmation."""
    if not np.all(np.isfinite(history)):
        return False
    previous = float(np.median(history))
    current = float(np.median(np.concatenate([history[1:], [ase]])))
    return bool(previous < threshold and current >= previous and ase < threshold)


def adapted_gain(gain: float, previous_ase: float, ase: float, predicted: float,
                 config: ServoConfig) -> float:
    """The adaptive step policy (beyond the paper; trust-region style): the last step
    promised an ASE decrease of ``predicted`` (gain / eta of the way to the final target,
    on the linear model L_hat); if it delivered at least ``adaptive_accept`` of it, the
    gain grows by ``adaptive_increase``, else it shrinks by ``adaptive_decrease``; never
    below the paper's alpha (``config.gain``) nor above ``adaptive_gain_max``."""
    if not predicted > 0.0 or not np.isfinite(previous_ase):
        return gain
    ratio = (previous_ase - ase) / predicted
    factor = config.adaptive_increase if ratio >= config.adaptive_accept \
        else config.adaptive_decrease
    return float(np.clip(gain * factor, config.gain, config.adaptive_gain_max))


def noise_floor_gain(feature_step: np.ndarray, noise: float, margin: float) -> float:
    """The adaptive policy's smallest gain: the one whose planned feature change
    alpha ||s - s*|| is ``margin`` x the noise of the k features, ``noise`` x sqrt(k)
    (``noise``: the window's contour noise per coordinate, ``pca_feature.window_noise``;
    white noise puts it on every feature). A smaller step drowns in the noise: the
    receding window then regresses the motions on noise, the estimate shrinks, the
    motions with it, and the servo stalls (errors in variables). 0 when there is no step
    or the noise is unknown (NaN)."""
    size = float(np.linalg.norm(feature_step))
    if not (size > 0.0 and np.isfinite(noise)):
        return 0.0
    return margin * noise * np.sqrt(feature_step.size) / size


#: A servo motion below this fraction of the initial amplitudes (every coordinate) is rest.
REST = 1e-9
#: ... and one below this fraction may leave a rendered image unchanged (a pixel or so).
STATIC = 0.05


def at_rest(motion: np.ndarray, amplitudes: np.ndarray) -> bool:
    """Whether a motion is no motion at all (a fixed point of the control law): below
    ``REST`` x the initial amplitudes in every coordinate."""
    return bool(np.all(np.abs(motion) <= REST * amplitudes))


def recovery_motion(seed: int, attempt: int, j: int, amplitudes: np.ndarray) -> np.ndarray:
    """The j-th of the M motions of recovery ``attempt`` (1, 2, ...): uniform in +- the
    initial amplitudes, like the initialisation, seeded by (seed, attempt, j)."""
    rng = np.random.default_rng([seed, 7919, attempt, j])
    return amplitudes * rng.uniform(-1.0, 1.0, amplitudes.size)


class LocalTarget(NamedTuple):  # a tuple: the servo makes one per frame
    feature: np.ndarray  # s*_i (k,)
    eta: int  # the eta of Algorithm 1 that was accepted
    psi: float  # Psi_eta of that eta


def local_target(basis: np.ndarray, mean: np.ndarray, contour: np.ndarray,
                 target: np.ndarray, k: int, epsilon: float = 0.8,
                 eta_max: int = 1000, norm: str = "l2") -> LocalTarget:
    """Algorithm 1: the local target s*_i for contour c_i and final target c*.

    ``basis`` is U_i, thin (2K x m: the window's span, ``pca_subspace``) or full
    (2K x 2K); ``mean`` the window mean c_bar_i. ``norm``: "l1" is the paper's Psi
    (sums of |s^p_j|), which depends on the null-space basis, so it needs the full
    U_i; "l2" sums s^p_j^2, the share of the local target's energy inside the
    k-dimensional subspace, which is independent of the null-space basis and mirrors
    the explained variance Upsilon(k) (a ratio of eigenvalues, i.e. of squared
    projections). With s^p_eta = a + b / eta (a = U^T (c_i - c_bar), b = U^T c_e)
    the L2 Psi is a ratio of two quadratics in 1/eta: the numerator from a, b's first
    k entries, the denominator ||c_i - c_bar + c_e / eta||^2 over all 2K directions
    (||c_e||^2 covers the null space: a vanishes there), so any basis will do and
    every eta costs a few flops. Equal to round-off to ``local_target_reference``
    (the literal scan over all 2K directions).
    """
    if norm not in PSI_NORMS:
        raise ValueError(f"local target norm must be one of {PSI_NORMS}, got {norm!r}")
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"local target threshold epsilon must be in [0, 1], got {epsilon}")
    if eta_max < 1:
        raise ValueError(f"eta_max must be >= 1, got {eta_max}")
    if norm == "l1" and basis.shape[1] < basis.shape[0]:
        raise ValueError("the L1 Psi depends on the null-space basis: it needs the full "
                         "2K x 2K basis (pca_subspace(..., full=True))")
    difference = target - contour  # c_e
    current = basis.T @ (contour - mean)  # a: s^p at eta = infinity
    error = basis.T @ difference  # b = U^T c_e
    if norm == "l2":
        eta, psi = _l2_first_accepted(current, error, float(difference @ difference), k,
                                      epsilon, eta_max)
    else:
        eta, psi = _first_accepted(_l1_psi(current, error, k), 1, 0.0, epsilon, eta_max)
    return LocalTarget(current[:k] + error[:k] / eta, eta, psi)


def _first_accepted(psi_of, first: int, psi_previous: float, epsilon: float,
                    eta_max: int) -> tuple[int, float]:
    """Algorithm 1's loop from eta = ``first`` (Psi_{first-1} = ``psi_previous``): the
    first eta with Psi_eta >= epsilon or Psi_eta < Psi_{eta-1}, else eta_max (the
    target closest to the current contour tried). ``psi_of`` maps etas to Psi; a
    few are tried before scanning the rest."""
    for etas in (np.arange(float(first), min(first + 15, eta_max) + 1.0),
                 np.arange(first + 16.0, eta_max + 1.0)):
        if etas.size == 0:
            continue
        psi = psi_of(etas)
        previous = np.empty_like(psi)
        previous[0], previous[1:] = psi_previous, psi[:-1]
        accepted = np.flatnonzero((psi >= epsilon) | (psi < previous))
        if accepted.size:
            return int(etas[accepted[0]]), float(psi[accepted[0]])
        psi_previous = float(psi[-1])
    return eta_max, float(psi_of(np.array([float(eta_max)]))[0])


def _l2_first_accepted(current: np.ndarray, error: np.ndarray, error_energy: float, k: int,
                       epsilon: float, eta_max: int) -> tuple[int, float]:
    """Algorithm 1 with the L2 Psi, from six inner products: the first etas in plain
    floats (one is usually accepted), the rest vectorised."""
    pair = np.vstack((current, error))
    (head_aa, head_ab), (_, head_bb) = (pair[:, :k] @ pair[:, :k].T).tolist()
    (aa, ab), (_, bb) = (pair @ pair.T).tolist()
    # All 2K directions: ||c_e||^2 (round-off may make the basis' share exceed it by
    # an ulp when the thin basis holds all of c_e).
    bb = max(bb, error_energy)

    def psi_of(etas):  # floats or arrays of etas
        inverse = 1.0 / etas
        numerator = head_aa + inverse * (2.0 * head_ab + inverse * head_bb)
        total = aa + inverse * (2.0 * ab + inverse * bb)
        if np.ndim(total) == 0:
            return numerator / total if total > 0.0 else 1.0  # see _psi_ratio
        return _psi_ratio(numerator, total)

    psi_previous = 0.0
    for eta in range(1, min(eta_max, 16) + 1):
        psi = psi_of(float(eta))
        if psi >= epsilon or psi < psi_previous:
            return eta, psi
        psi_previous = psi
    if eta_max <= 16:
        return eta_max, psi_previous
    return _first_accepted(psi_of, 17, psi_previous, epsilon, eta_max)


def _l1_psi(current: np.ndarray, error: np.ndarray, k: int):
    """Psi_eta (L1, the paper's) for an array of etas, over the full basis. c_i - c_bar
    lies in the span of the window, so ``current`` vanishes (to round-off) beyond the
    window's rank: there |s^p_j| = |error_j| / eta exactly. Splitting those components
    off makes scanning every eta cheap."""
    size = np.abs(current)
    head = size > 1e-12 * max(size.max(), 1e-300)
    head[:k] = True  # the head's first k entries are s^p's first k: Psi's numerator
    head_current, head_error = current[head], error[head]
    tail_sum = float(np.abs(error[~head]).sum())

    def psi_of(etas: np.ndarray) -> np.ndarray:
        magnitude = np.abs(head_current + head_error / etas[:, None])
        return _psi_ratio(magnitude[:, :k].sum(axis=1),
                          magnitude.sum(axis=1) + tail_sum / etas)
    return psi_of


def _psi_ratio(numerator: np.ndarray, total: np.ndarray) -> np.ndarray:
    """Psi = numerator / total per eta; a projection that is exactly zero lies in (every)
    subspace: Psi = 1."""
    return np.divide(numerator, total, out=np.ones_like(total), where=total > 0.0)


def local_target_reference(full_basis: np.ndarray, mean: np.ndarray, contour: np.ndarray,
                           target: np.ndarray, k: int, epsilon: float = 0.8,
                           eta_max: int = 1000, norm: str = "l2") -> LocalTarget:
    """Algorithm 1 as the paper writes it, the reference ``local_target`` is tested
    against: with the full 2K x 2K basis, s^p_eta = U^T (c_i + c_e / eta - c_bar) over
    all 2K directions, for eta = 1, 2, ... until Psi_eta >= epsilon or
    Psi_eta < Psi_{eta-1} (capped at eta_max). O(K^2 eta_max): a reference, not the
    servo's."""
    power = 1 if norm == "l1" else 2
    current = full_basis.T @ (contour - mean)
    error = full_basis.T @ (target - contour)
    previous = 0.0
    for eta in range(1, eta_max + 1):
        projection = current + error / eta
        magnitude = np.abs(projection) ** power
        total = float(magnitude.sum())
        psi = float(magnitude[:k].sum()) / total if total > 0.0 else 1.0
        if psi >= epsilon or psi < previous:
            break
        previous = psi
    return LocalTarget(projection[:k], eta, psi)


def control_motion(interaction_matrix_inverse: np.ndarray, feature: np.ndarray,
                   local_target_feature: np.ndarray, gain: float) -> np.ndarray:
    """delta_r = -alpha G (s - s*) (eqs. one-step-ctrl and one-step-ctrl-inv)."""
    return -gain * interaction_matrix_inverse @ (feature - local_target_feature)


def normalized_control_motion(interaction_matrix_inverse: np.ndarray, feature: np.ndarray,
                              target_feature: np.ndarray, step: float,
                              scale: np.ndarray) -> np.ndarray:
    """The baselines' law (paper Sect. 5): the direction of -G (s - s*), normalised,
    times ``step``, in units of ``scale`` (the initial motion amplitudes, so that a
    metre and a radian are not added): ``dr = -step * scale * u / |u|`` with
    ``u = G (s - s*) / scale``. Zero when the error is zero."""
    direction = interaction_matrix_inverse @ (feature - target_feature) / scale
    norm = float(np.linalg.norm(direction))
    if not norm > 0.0:
        return np.zeros_like(scale)
    return -step * scale * direction / norm


def excitation_motion(seed: int, iteration: int, excitation: float,
                      amplitudes: np.ndarray) -> np.ndarray:
    """Persistent excitation (not in the paper): a random motion uniform in
    +-``excitation`` x the initial motion amplitudes, a pure function of (seed,
    iteration) so that runs stay reproducible and contexts independent."""
    rng = np.random.default_rng([seed, iteration])
    return excitation * amplitudes * rng.uniform(-1.0, 1.0, amplitudes.size)


def limit_motion(motion: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, bool]:
    """Scale ``motion`` down (keeping its direction) so that |motion_j| <= limit_j.

    Returns the motion and whether it was limited. A safety net, not in the paper:
    a badly conditioned estimate must not throw the robot across the workspace.
    """
    ratio = float(np.max(np.abs(motion) / limit))
    if ratio <= 1.0:
        return motion, False
    return motion / ratio, True


class PlanarWorkspace(NamedTuple):
    """Where the servo may command the robot: a box of planar poses (x, y, theta) and a
    disc of reachable grasp points (x, y) (a cable's held tip within its reach of the
    clamped one; unbounded by default)."""

    lower: np.ndarray
    upper: np.ndarray
    reach_center: np.ndarray = np.zeros(2)
    reach_radius: float = np.inf

    @staticmethod
    def of(workspace) -> PlanarWorkspace:
        """From None (unbounded), (lower, upper), (lower, upper, center, radius) or a
        PlanarWorkspace; a ValueError when it is malformed or empty."""
        if workspace is None:
            return PlanarWorkspace(np.full(3, -np.inf), np.full(3, np.inf))
        lower, upper, *reach = workspace
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        if lower.shape != (3,) or upper.shape != (3,) or np.any(lower >= upper):
            raise ValueError("workspace must be (lower, upper), 3 values each, lower < upper")
        center, radius = (np.zeros(2), np.inf) if not reach else (
            np.asarray(reach[0], dtype=float), float(reach[1]))
        if center.shape != (2,) or not np.all(np.isfinite(center)) or not radius > 0:
            raise ValueError("workspace reach needs a finite centre (x, y) and a radius > 0")
        return PlanarWorkspace(lower, upper, center, radius)

    def contains(self, pose: np.ndarray) -> bool:
        return bool(np.all(pose >= self.lower) and np.all(pose <= self.upper) and
                    np.hypot(*(pose[:2] - self.reach_center)) <= self.reach_radius * (1 + 1e-12))

    def clamp(self, command: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """``command`` moved into the workspace: into the box, onto the reach disc towards
        its centre, into the box again; ``fallback`` (a pose inside: the current one) in
        the rare corner where that still leaves the disc."""
        command = np.clip(command, self.lower, self.upper)
        offset = command[:2] - self.reach_center
        distance = float(np.hypot(*offset))
        if distance <= self.reach_radius:
            return command
        command[:2] = self.reach_center + offset * (self.reach_radius / distance)
        command = np.clip(command, self.lower, self.upper)
        return command if self.contains(command) else fallback.copy()


def initialization_motions(seed: int, window_size: int, translation_amplitude: float,
                           rotation_amplitude: float) -> np.ndarray:
    """M seeded random planar motions (M x 3): uniform in +-a_t, +-a_t, +-a_theta."""
    if translation_amplitude < 0 or rotation_amplitude < 0:
        raise ValueError("initialisation motion amplitudes must be >= 0")
    rng = np.random.default_rng(seed)
    amplitude = np.array([translation_amplitude, translation_amplitude, rotation_amplitude])
    return rng.uniform(-1.0, 1.0, size=(window_size, 3)) * amplitude


@dataclass(frozen=True)
class ServoStep:
    """Everything the controller decides in one servo period."""

    command: np.ndarray  # r_{i+1}
    motion: np.ndarray  # delta_r_i
    status: ServoStatus
    ase: float
    local_target: np.ndarray
    eta: int
    best_ase: float  # the stall detector's best ASE so far, and its iteration
    best_iteration: int
    history: np.ndarray  # the robust rule's last h servo frames' ASE
    recovery: tuple[int, int]  # recoveries started, iteration the last one started
    holding_run: int  # frames in a row without a usable contour
    # step_policy adaptive: (alpha_i, the ASE decrease it predicted); None: unchanged
    gain: tuple[float, float] | None = None


@dataclass
class _Run:
    """The run's bookkeeping as one step reads it from the Context, updated as the step
    decides (this frame's ASE, the stall detector's best, the recoveries), and the
    ServoSteps it makes from it."""

    iteration: int
    pose: np.ndarray  # r_i
    previous_status: ServoStatus
    previous_ase: float
    ase: float  # this frame's once read, until then the previous one
    best_ase: float
    best_iteration: int
    history: np.ndarray
    attempts: int  # recoveries started
    started: int  # iteration the last one started (-1: none)
    holding_run: int  # frames in a row without a usable contour, before this one
    no_target: np.ndarray  # the local target of a step that has none (zeros, k)

    def _make(self, command, status, target=None, eta=0, holding_run=0, gain=None):
        return ServoStep(command, command - self.pose, status, self.ase,
                         self.no_target if target is None else target, eta, self.best_ase,
                         self.best_iteration, self.history, (self.attempts, self.started),
                         holding_run, gain)

    def hold(self, status: ServoStatus, holding_run: int = 0) -> ServoStep:
        """Stay at r_i."""
        return self._make(self.pose, status, holding_run=holding_run)

    def move(self, motion: np.ndarray, status: ServoStatus,
             workspace: PlanarWorkspace) -> ServoStep:
        """A motion that is not the control law's (initialisation, recovery), within the
        workspace."""
        return self._make(workspace.clamp(self.pose + motion, self.pose), status)

    def step(self, command: np.ndarray, status: ServoStatus, target: LocalTarget,
             gain: tuple[float, float]) -> ServoStep:
        """The control law's step to ``command`` towards ``target``."""
        return self._make(command, status, target.feature, target.eta, gain=gain)


class ServoController(LeafSystem):
    """Local target + one-step control law + initialisation + termination.

    .. pydrake_system::

        name: ServoController
        input_ports:
        - feature
        - window_basis (local_target only)
        - mean_contour (local_target only)
        - target_feature (without local_target)
        - latest_contour
        - target_contour
        - interaction_matrix_inverse
        - contour_valid
        - frame_verdict (optional)
        - window_noise (optional)
        output_ports:
        - pose_command
        - status
        - ase
        - local_target

    Inputs come from ``PcaFeature`` (``feature``, ``basis``, ``mean_contour``,
    ``latest_contour``, ``contour_valid``: when the last frame had no usable contour
    the controller holds the pose, says HOLDING, and resumes where it was when
    contours return; ``window_noise``: the window's contour noise, the adaptive step
    policy's gain floor), the ``InteractionMatrixEstimator``
    (``interaction_matrix_inverse``, n x k column-major) and the final target
    contour c* (2K). ``pose_command`` is r_{i+1} (x, y, theta; metres, radians),
    ``status`` a ``ServoStatus`` code, ``ase`` ASE_i in pixels (NaN before the
    first decision), ``local_target`` s*_i.

    Baselines (a method whose feature is not PCA): the feature target s* is the
    ``target_feature`` input (Fourier coefficients or image moments of c*) instead
    of Algorithm 1 on the PCA subspace; with normalised control the motion is the
    normalised direction of -G (s - s*) times that step, in units of the
    initialisation amplitudes (``normalized_control_motion``), as the paper's
    comparison does. Initialisation, ASE, termination, limits and holding are the
    same for every method.

    Timing: the PCA feature and the estimator sample at t_i = i * period; this
    controller decides at t_i + ``latency`` (the computation delay of a real
    loop; 0 < latency < period), from their freshly updated outputs, and stores
    the decision in its discrete state. All outputs read that state only, so
    they are constant between decisions and cheap to evaluate every plant step.
    The Context holds r, the iteration and frame counts, ASE_i, the status, s*_i and
    the run's bookkeeping (the stall detector's best ASE, the termination frame, the
    robust rule's ASE history, the recoveries, the frames held in a row); the
    M initialisation motions are a numeric parameter (seeded).

    Stall (beyond the paper's rule, which cannot end a run that never gets below the
    threshold): when the best ASE has not improved by ``stall_tolerance`` for
    ``stall_iterations`` iterations, the status becomes STALLED and the pose is held.
    """

    def __init__(self, config: ServoConfig, method: ServoMethod, num_features: int,
                 object_length: float, initial_pose, workspace, seed: int):
        """``config``: the servo parameters (alpha, Algorithm 1's epsilon, eta_max and
        norm, termination, stall, motion limit, excitation, period and latency);
        ``method``: the local target of Algorithm 1 (PCA) or the feature stage's target
        (baselines), plain or normalised control; ``num_features``: k; ``object_length``
        scales the initial motions (``ServoConfig.motion_amplitudes``);
        ``initial_pose``: r_0; ``workspace``: a ``PlanarWorkspace`` (or what
        ``PlanarWorkspace.of`` takes: None, unbounded; (lower, upper) box of planar poses;
        (lower, upper, reach centre, reach radius)); ``seed``: of the initial motions and
        the excitation."""
        super().__init__()
        config = config.validated_copy()
        self._config = config
        self._psi_norm = config.local_target_norm
        self._amplitudes = config.motion_amplitudes(object_length)
        self._motion_limit = config.motion_limit_factor * self._amplitudes
        self._local_target = method.feature == "pca"
        self._normalized_step = config.normalized_step if method.normalized_control else None
        self._excitation, self._seed = config.excitation, seed
        initial_pose = np.asarray(initial_pose, dtype=float)
        if initial_pose.shape != (3,) or not np.all(np.isfinite(initial_pose)):
            raise ValueError(f"initial pose must be finite (x, y, theta), got {initial_pose}")
        self._workspace = PlanarWorkspace.of(workspace)
        if not self._workspace.contains(initial_pose):
            raise ValueError(f"initial pose {initial_pose} is outside the workspace")
        num_samples, window_size = config.num_samples, config.window_size
        self._K, self._k, self._M = num_samples, num_features, window_size
        self._gain = config.gain
        self._epsilon, self._eta_max = config.local_target_threshold, config.local_target_eta_max
        self._threshold, self._hold = config.ase_threshold, config.hold_on_convergence
        local_target = self._local_target
        period, latency = config.period, config.latency
        n_coords = 2 * num_samples

        self._feature_port = self.DeclareVectorInputPort("feature", num_features)
        if local_target:
            self._basis_columns = n_coords if config.local_target_norm == "l1" else min(
                n_coords, window_size + 1)
            self._basis_port = self.DeclareVectorInputPort(
                "window_basis", n_coords * self._basis_columns)
            self._mean_port = self.DeclareVectorInputPort("mean_contour", n_coords)
            target_inputs = (self._basis_port, self._mean_port)
        else:
            self._target_feature_port = self.DeclareVectorInputPort("target_feature",
                                                                    num_features)
            target_inputs = (self._target_feature_port,)
        self._latest_port = self.DeclareVectorInputPort("latest_contour", n_coords)
        self._target_port = self.DeclareVectorInputPort("target_contour", n_coords)
        self._inverse_port = self.DeclareVectorInputPort(
            "interaction_matrix_inverse", 3 * num_features)
        self._valid_port = self.DeclareVectorInputPort("contour_valid", 1)
        # The frame gate's verdict (optional): tells a repeated frame from a missing one.
        self._verdict_port = self.DeclareVectorInputPort("frame_verdict", 1)
        # The PCA window's noise level (optional): the adaptive policy's gain floor.
        self._noise_port = self.DeclareVectorInputPort("window_noise", 1)
        self._static_frames = max(3, config.lost_frames // 2)

        self._pose_state = self.DeclareDiscreteState(initial_pose)
        self._iteration_state = self.DeclareDiscreteState(1)
        self._ase_state = self.DeclareDiscreteState([np.nan])
        self._status_state = self.DeclareDiscreteState([float(ServoStatus.INITIALISING)])
        self._local_target_state = self.DeclareDiscreteState(num_features)
        self._holding_state = self.DeclareDiscreteState([0.0])
        # Bookkeeping of the run, in the Context: frames decided (with or without a
        # contour), the stall detector's best ASE and its iteration, and the frame at
        # which the termination was first met (-1: not yet).
        self._frame_state = self.DeclareDiscreteState(1)
        self._best_state = self.DeclareDiscreteState([np.inf, 0.0])
        self._termination_state = self.DeclareDiscreteState([-1.0])
        # The robust rule's last h servo frames' ASE (NaN until filled), recoveries started
        # and the iteration the last one started (-1: none), frames in a row held.
        self._robust = config.termination == "robust"
        self._history_state = self.DeclareDiscreteState(
            np.full(config.termination_median if self._robust else 1, np.nan))
        self._recovery_state = self.DeclareDiscreteState([0.0, -1.0])
        self._holding_run_state = self.DeclareDiscreteState([0.0])
        # The step policy's gain alpha_i and the ASE decrease its last step predicted.
        self._adaptive = config.step_policy == "adaptive"
        self._gain_state = self.DeclareDiscreteState([config.gain, 0.0])
        self._last_motion_state = self.DeclareDiscreteState(3)  # the last decided dr
        motions = initialization_motions(seed, window_size, *self._amplitudes[1:])
        self._motions_param = self.DeclareNumericParameter(BasicVector(motions.ravel()))
        self.DeclarePeriodicDiscreteUpdateEvent(period, latency, self._decide)

        tickets = {port.ticket() for port in (
            self._feature_port, *target_inputs, self._latest_port,
            self._target_port, self._inverse_port, self._valid_port, self._verdict_port,
            self._noise_port)}
        tickets |= {self.discrete_state_ticket(s) for s in (
            self._pose_state, self._iteration_state, self._ase_state, self._status_state,
            self._best_state, self._history_state, self._recovery_state,
            self._holding_run_state, self._gain_state, self._last_motion_state)}
        tickets.add(self.numeric_parameter_ticket(NumericParameterIndex(self._motions_param)))
        self._step_cache = self.DeclareCacheEntry(
            "servo step", object_cache_producer(self._calc_step), tickets)

        self._command_port = self.DeclareStateOutputPort("pose_command", self._pose_state)
        self._status_port = self.DeclareVectorOutputPort(
            "status", 1, self._calc_status,
            {self.discrete_state_ticket(self._status_state),
             self.discrete_state_ticket(self._holding_state)})
        self._ase_port = self.DeclareStateOutputPort("ase", self._ase_state)
        self._local_target_port = self.DeclareStateOutputPort("local_target",
                                                              self._local_target_state)

    # Port accessors.
    def get_feature_input_port(self):
        return self._feature_port

    def get_window_basis_input_port(self):
        return self._basis_port

    def get_mean_contour_input_port(self):
        return self._mean_port

    def get_target_feature_input_port(self):
        return self._target_feature_port

    def get_latest_contour_input_port(self):
        return self._latest_port

    def get_target_contour_input_port(self):
        return self._target_port

    def get_interaction_matrix_inverse_input_port(self):
        return self._inverse_port

    def get_contour_valid_input_port(self):
        return self._valid_port

    def get_frame_verdict_input_port(self):
        return self._verdict_port

    def get_window_noise_input_port(self):
        return self._noise_port

    def get_pose_command_output_port(self):
        return self._command_port

    def get_status_output_port(self):
        return self._status_port

    def get_ase_output_port(self):
        return self._ase_port

    def get_local_target_output_port(self):
        return self._local_target_port

    # Context access.
    def step(self, context) -> ServoStep:
        """The decision the next event will store, from the current inputs and state."""
        return self._step_cache.Eval(context)

    def iteration(self, context) -> int:
        """Number of decisions taken so far."""
        return int(context.get_discrete_state(self._iteration_state).get_value()[0])

    def frame(self, context) -> int:
        """Number of decision instants so far (servo periods, with or without a contour)."""
        return int(context.get_discrete_state(self._frame_state).get_value()[0])

    def termination_frame(self, context) -> int | None:
        """The frame at which the paper's termination was first met, or None."""
        frame = context.get_discrete_state(self._termination_state).get_value()[0]
        return None if frame < 0 else int(frame)

    def recoveries(self, context) -> int:
        """Recoveries (re-excitations after a stall) started so far."""
        return int(context.get_discrete_state(self._recovery_state).get_value()[0])

    def phase(self, context) -> ServoStatus:
        """The servo's phase (the last status decided with a contour)."""
        return ServoStatus(int(context.get_discrete_state(self._status_state).get_value()[0]))

    def initialization_motions(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._motions_param).get_value().reshape(
            self._M, 3)

    def set_initialization_motions(self, context, motions: np.ndarray) -> None:
        motions = np.asarray(motions, dtype=float)
        if motions.shape != (self._M, 3):
            raise ValueError(f"initialisation motions must be M x 3 = {self._M} x 3")
        context.get_mutable_numeric_parameter(self._motions_param).SetFromVector(motions.ravel())

    def set_initial_pose(self, context, pose) -> None:
        context.SetDiscreteState(self._pose_state, np.asarray(pose, dtype=float))

    def set_progress(self, context, iteration: int, phase: ServoStatus, ase: float) -> None:
        """Put the servo at ``iteration`` in ``phase`` with ASE_{i-1} = ``ase`` (to start
        a context mid-run, e.g. in tests or after a restart)."""
        context.SetDiscreteState(self._iteration_state, [float(iteration)])
        context.SetDiscreteState(self._status_state, [float(phase)])
        context.SetDiscreteState(self._ase_state, [float(ase)])
        history = context.get_discrete_state(self._history_state).get_value()
        context.SetDiscreteState(self._history_state, np.full(history.size, float(ase)))

    # Callbacks.
    def _calc_step(self, context, value):
        run = self._read_run(context)
        if self._valid_port.HasValue(context) and self._valid_port.Eval(context)[0] < 0.5:
            value.set_value(self._step_without_contour(context, run))
        else:
            value.set_value(self._step_with_contour(context, run))

    def _step_without_contour(self, context, run: _Run) -> ServoStep:
        """No usable contour this frame: hold; lost after ``lost_frames`` in a row, or,
        when the servo hardly moved and the camera shows the same frame, frame after
        frame, the scene is at rest (a fixed point the image cannot resolve)."""
        held = run.holding_run + 1
        if self._scene_at_rest(context, held, run.iteration, run.previous_status):
            if run.previous_ase < self._threshold:
                return run.hold(ServoStatus.CONVERGED)
            return self._stuck(run)
        lost = held >= self._config.lost_frames and run.previous_status not in (
            ServoStatus.CONVERGED, ServoStatus.STALLED)
        return run.hold(ServoStatus.LOST if lost else ServoStatus.HOLDING, holding_run=held)

    def _step_with_contour(self, context, run: _Run) -> ServoStep:
        """Initialisation, termination, stall and recovery, else the servo's motion."""
        contour = np.asarray(self._latest_port.Eval(context))
        target = np.asarray(self._target_port.Eval(context))
        if target.shape != contour.shape or not np.all(np.isfinite(target)):
            raise ValueError("the target contour must be 2K finite pixel coordinates")
        if not np.all(np.isfinite(contour)):
            raise RuntimeError("the servo controller decided before any contour was sampled: "
                               "its latency must be > 0 after the PCA feature's sampling")
        i = run.iteration
        run.ase = average_sample_error(contour, target)
        if run.ase < run.best_ase * (1.0 - self._config.stall_tolerance):
            run.best_ase, run.best_iteration = run.ase, i
        if i < self._M:  # initialisation: the i-th random motion
            return run.move(self.initialization_motions(context)[i], ServoStatus.INITIALISING,
                            self._workspace)
        if self._robust:
            met = robust_termination_met(run.history, run.ase, self._threshold)
        else:
            met = i > self._M and termination_met(run.previous_ase, run.ase, self._threshold)
        run.history = np.concatenate([run.history[1:], [run.ase]])
        converged = run.previous_status == ServoStatus.CONVERGED or met
        recovering = run.started >= 0 and i < run.started + self._M
        if recovering and not converged:
            return self._recovery(run)
        if not converged and (run.previous_status == ServoStatus.STALLED or stall_met(
                i, run.best_iteration, self._M, self._config.stall_iterations)):
            return self._stuck(run)
        if converged and self._hold:
            return run.hold(ServoStatus.CONVERGED)
        return self._servo_motion(context, run, contour, target, converged)

    def _servo_motion(self, context, run: _Run, contour: np.ndarray, target: np.ndarray,
                      converged: bool) -> ServoStep:
        """The control law's step towards Algorithm 1's local target (or the baseline's
        feature target), with the step policy's gain, excitation and limits."""
        feature = np.asarray(self._feature_port.Eval(context))
        if self._local_target:
            basis = np.asarray(self._basis_port.Eval(context)).reshape(
                contour.size, self._basis_columns, order="F")
            target_i = local_target(basis, np.asarray(self._mean_port.Eval(context)),
                                    contour, target, self._k, self._epsilon, self._eta_max,
                                    self._psi_norm)
        else:
            target_i = LocalTarget(np.asarray(self._target_feature_port.Eval(context)), 0, 1.0)
        G = np.asarray(self._inverse_port.Eval(context)).reshape(3, self._k, order="F")
        gain = self._step_gain(context, run, feature - target_i.feature)
        if self._normalized_step is None:
            motion = control_motion(G, feature, target_i.feature, gain)
        else:
            motion = normalized_control_motion(G, feature, target_i.feature,
                                               self._normalized_step, self._amplitudes)
        if self._excitation > 0:
            motion = motion + excitation_motion(self._seed, run.iteration, self._excitation,
                                                self._amplitudes)
        status = ServoStatus.CONVERGED if converged else ServoStatus.SERVOING
        if self._robust and not converged and at_rest(motion, self._amplitudes):
            # A fixed point: no motion will change the next frame. Below the threshold
            # the ASE has stopped decreasing (terminated); above it the servo is stuck.
            if run.ase >= self._threshold:
                return self._stuck(run)
            if self._hold:
                return run.hold(ServoStatus.CONVERGED)
            status, converged = ServoStatus.CONVERGED, True
        limited_motion, limited = limit_motion(motion, self._motion_limit)
        command = self._workspace.clamp(run.pose + limited_motion, run.pose)
        # The linear model's promise: the step moves gain / eta of the way to c*.
        size = float(np.linalg.norm(motion))
        promised = gain / max(target_i.eta, 1) * run.ase * (
            float(np.linalg.norm(command - run.pose)) / size if size > 0 else 0.0)
        if not converged:
            if np.any(command != run.pose + limited_motion):
                status = ServoStatus.WORKSPACE_LIMITED
            elif limited:
                status = ServoStatus.MOTION_LIMITED
        return run.step(command, status, target_i, (gain, promised))

    def _step_gain(self, context, run: _Run, feature_step: np.ndarray) -> float:
        """alpha_i: the paper's constant alpha, or the adaptive policy's (trust region on
        the last step's promise, floored by the window's noise)."""
        gain, predicted = context.get_discrete_state(self._gain_state).get_value()
        if not self._adaptive:
            return float(gain)
        if run.iteration > self._M and run.previous_status != ServoStatus.RECOVERING:
            gain = adapted_gain(gain, run.previous_ase, run.ase, predicted, self._config)
        if self._noise_port.HasValue(context):
            floor = noise_floor_gain(feature_step, float(self._noise_port.Eval(context)[0]),
                                     self._config.adaptive_noise_margin)
            gain = min(max(gain, floor), self._config.adaptive_gain_max)
        return float(gain)

    def _stuck(self, run: _Run) -> ServoStep:
        """A fresh burst of M random motions (RECOVERING), or STALLED (held) when the
        recoveries are spent."""
        if run.previous_status == ServoStatus.STALLED or \
                run.attempts >= self._config.recoveries:
            return run.hold(ServoStatus.STALLED)
        run.attempts, run.started = run.attempts + 1, run.iteration
        return self._recovery(run)

    def _recovery(self, run: _Run) -> ServoStep:
        """This iteration's motion of the burst; the stall clock restarts after it."""
        motion = recovery_motion(self._seed, run.attempts, run.iteration - run.started,
                                 self._amplitudes)
        run.best_ase, run.best_iteration = np.inf, run.started + self._M
        return run.move(motion, ServoStatus.RECOVERING, self._workspace)

    def _read_run(self, context) -> _Run:
        status = self.phase(context)
        ase = float(context.get_discrete_state(self._ase_state).get_value()[0])
        best_ase, best_iteration = context.get_discrete_state(self._best_state).get_value()
        attempts, started = context.get_discrete_state(self._recovery_state).get_value()
        return _Run(
            iteration=self.iteration(context),
            pose=context.get_discrete_state(self._pose_state).get_value().copy(),
            previous_status=status, previous_ase=ase, ase=ase, best_ase=float(best_ase),
            best_iteration=int(best_iteration),
            history=context.get_discrete_state(self._history_state).get_value().copy(),
            attempts=int(attempts), started=int(started),
            holding_run=int(context.get_discrete_state(self._holding_run_state).get_value()[0]),
            no_target=np.zeros(self._k))

    def _scene_at_rest(self, context, run: int, i: int, previous_status: ServoStatus) -> bool:
        """Robust loop: ``static_frames`` repeated frames in a row (the frame gate's
        DUPLICATE) after a servo motion below ``STATIC`` x the initial amplitudes. A camera
        that repeats a frame now and then does not do it 15 times in a row; a servo whose
        step no longer changes the image would otherwise wait for a new frame forever."""
        if not (self._robust and self._verdict_port.HasValue(context)) or i <= self._M:
            return False
        if previous_status not in (ServoStatus.SERVOING, ServoStatus.MOTION_LIMITED,
                                   ServoStatus.WORKSPACE_LIMITED):
            return False
        if self._verdict_port.Eval(context)[0] != FrameVerdict.DUPLICATE or \
                run < self._static_frames:
            return False
        last = context.get_discrete_state(self._last_motion_state).get_value()
        return bool(np.all(np.abs(last) <= STATIC * self._amplitudes))

    def _calc_status(self, context, output):
        holding = context.get_discrete_state(self._holding_state).get_value()[0] > 0.5
        phase = context.get_discrete_state(self._status_state).get_value()[0]
        if holding and phase != ServoStatus.LOST:
            phase = float(ServoStatus.HOLDING)
        output.SetFromVector([phase])

    def _decide(self, context, discrete_state):
        step = self.step(context)
        frame = self.frame(context)
        discrete_state.get_mutable_vector(self._frame_state).SetFromVector([frame + 1])
        holding = step.status in (ServoStatus.HOLDING, ServoStatus.LOST)
        discrete_state.get_mutable_vector(self._holding_state).SetFromVector([float(holding)])
        discrete_state.get_mutable_vector(self._holding_run_state).SetFromVector(
            [step.holding_run])
        if step.status == ServoStatus.LOST:  # the run ends: the phase says why
            discrete_state.get_mutable_vector(self._status_state).SetFromVector(
                [float(ServoStatus.LOST)])
        if holding:  # pose, iteration, ASE and phase resume as they were with contours
            return
        if step.status == ServoStatus.CONVERGED and self.termination_frame(context) is None:
            discrete_state.get_mutable_vector(self._termination_state).SetFromVector([frame])
        discrete_state.get_mutable_vector(self._best_state).SetFromVector(
            [step.best_ase, step.best_iteration])
        discrete_state.get_mutable_vector(self._history_state).SetFromVector(step.history)
        discrete_state.get_mutable_vector(self._recovery_state).SetFromVector(step.recovery)
        if step.gain is not None:
            discrete_state.get_mutable_vector(self._gain_state).SetFromVector(step.gain)
        discrete_state.get_mutable_vector(self._pose_state).SetFromVector(step.command)
        discrete_state.get_mutable_vector(self._last_motion_state).SetFromVector(step.motion)
        discrete_state.get_mutable_vector(self._status_state).SetFromVector([float(step.status)])
        discrete_state.get_mutable_vector(self._iteration_state).SetFromVector(
            [self.iteration(context) + 1])
        discrete_state.get_mutable_vector(self._ase_state).SetFromVector([step.ase])
        discrete_state.get_mutable_vector(self._local_target_state).SetFromVector(
            step.local_target)
