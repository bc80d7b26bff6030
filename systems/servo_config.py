"""The servo's parameters: one object, the one place their defaults are written.

Every servo stage (``PcaFeature``, the baselines' feature stages,
``InteractionMatrixEstimator``, ``ServoController``) takes a ``ServoConfig`` and
nothing with a default of its own, the way Drake's systems take their parameter
objects (``DifferentialInverseKinematicsParameters``). A stage keeps its own copy,
validated when it is made, so later edits of the caller's object change nothing.
Scenarios load it from YAML (``servo:``) and validate it at load.

The method (``pca-inverse``, ``pca-direct``, ``pca-broyden``, ``fourier``,
``moments``) is not a servo parameter but the choice of stages: ``SERVO_METHODS``.
"""

import copy
from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from systems.pose_space import POSE_SPACES, PoseSpace, pose_space
from systems.ranges import Range, range_problems

PSI_NORMS = ("l1", "l2")
TERMINATIONS = ("robust", "paper")
STEP_POLICIES = ("constant", "adaptive")
CONTROLS = ("proportional", "normalized")
#: What the servo does with a frame some of whose samples the sensor could not see (NaN):
#: "hold" (the paper's: no contour), "complete" (systems/occlusion.py).
OCCLUSIONS = ("hold", "complete")
MAX_SAMPLES = 2000  # K: more samples than a camera's outline carries
#: The contours a servo takes: "2d", (u, v) per sample (2K); "rgbd", (u, v) per sample
#: then the depth of each one, weighted into pixels (3K: systems/contour_depth.py).
CONTOURS = ("2d", "rgbd")
MOMENTS_NEED_A_CLOSED_CONTOUR = (
    "the image-moments baseline needs a closed contour (a rigid object's outline); a "
    "cable's contour is open: use pca-inverse, pca-direct, pca-broyden or fourier")


@dataclass(frozen=True)
class ServoMethod:
    """Which stages a ``--method`` name wires: the feature stage, how the interaction
    matrix is found, which matrix is estimated, and the control law."""

    feature: str  # "pca" (ours) | "fourier" | "moments" (the paper's baselines)
    estimator: str  # "receding_horizon" | "broyden" | "analytic" (moments)
    estimate: str  # "inverse": eq. intMatInvEst; "direct": eq. intMatEst
    normalized_control: bool  # the baselines always: dr = step x unit direction


SERVO_METHODS = {
    "pca-inverse": ServoMethod("pca", "receding_horizon", "inverse", False),  # eq. ctrl-inv
    "pca-direct": ServoMethod("pca", "receding_horizon", "direct", False),  # eq. one-step-ctrl
    # The paper's Broyden update law (Sect. 5) of the direct matrix, with PCA features.
    "pca-broyden": ServoMethod("pca", "broyden", "direct", False),
    # Baselines (paper Sect. 5): first-order Fourier coefficients with an online
    # (receding-horizon, direct) Jacobian; image moments with the analytic matrix.
    "fourier": ServoMethod("fourier", "receding_horizon", "direct", True),
    "moments": ServoMethod("moments", "analytic", "direct", True),
}


def method_problems(config: "ServoConfig", method: str, closed_contour: bool) -> list[str]:
    """What keeps ``method`` from servoing with ``config`` (a valid config) on a closed or
    open contour: the one check the servo diagram and the scenario share."""
    spec = servo_method(method)
    problems = []
    if spec.feature != "pca" and config.rgbd:
        problems.append("an RGB-D contour needs a PCA method (pca-inverse, pca-direct, "
                        "pca-broyden): the baselines' features are of the 2-D outline")
    if spec.feature != "pca" and config.occlusion == "complete":
        problems.append("servo.occlusion complete needs a PCA method (pca-inverse, "
                        "pca-direct, pca-broyden): the hidden samples come from the PCA "
                        "window's model")
    if spec.feature == "moments":
        if config.pose_space.spatial:
            problems.append("the image-moments baseline is planar (its analytic interaction "
                            "matrix has x, y, theta columns): a spatial servo needs a PCA or "
                            "Fourier method")
        if not closed_contour:
            problems.append(MOMENTS_NEED_A_CLOSED_CONTOUR)
    return problems


def servo_method(name: str) -> ServoMethod:
    if name not in SERVO_METHODS:
        raise ValueError(f"unknown method {name!r}; choose from {sorted(SERVO_METHODS)}")
    return SERVO_METHODS[name]


@dataclass
class ServoConfig:
    """Parameters of the servo (paper defaults, Sect. 6 'Experiments')."""

    num_samples: int = 50  # K, contour samples
    # m: 3 = planar motions (x, y, theta; the paper's experiments), 6 = spatial ones (a
    # world-frame twist: x, y, z and a rotation vector; systems/pose_space.py).
    motion_dimension: int = 3
    # The DoFs the servo commands (of its pose space's ``dof_names``: x, y, z, rx, ry, rz
    # spatial, x, y, rz planar); the others hold their initial value, no motion is asked
    # of them and the estimator leaves them out. None: all m. A direction the contour
    # cannot see (a torsion-free cable's roll about its tangent) is one to leave out.
    dofs: list[str] | None = None
    # The contour (CONTOURS): "2d" (the paper) or "rgbd" (u, v of each sample, then its
    # depth along the camera's axis times depth_weight, px per m: no intrinsics, as the
    # paper; the ASE and its threshold stay on (u, v)). The default weight is the one
    # `python -m benchmarks.reproduce depth_weights` picks on plate_6dof's camera.
    contour: str = "2d"
    depth_weight: float = 250.0
    window_size: int = 5  # M, receding window (and number of initial motions)
    num_features: int = 3  # k = n
    gain: float = 0.01  # alpha
    # The control law of our methods: "proportional", dr = -alpha G (s - s*) (eqs.
    # one-step-ctrl, one-step-ctrl-inv), or "normalized", the direction of -G (s - s*)
    # times a fixed step of alpha x the object length (the paper's Sect. 5 comparisons
    # "normalize the computed control action and then multiply by the same gain factor
    # 0.01"; the baselines always move so). The step policy acts on the proportional law.
    control: str = "proportional"
    # "adaptive" (the default, beyond the paper): alpha_i grows by adaptive_increase
    # while the steps deliver adaptive_accept of the ASE decrease L_hat promised,
    # shrinks by adaptive_decrease when not; in [gain, adaptive_gain_max]
    # (systems.control_law.adapted_gain), and never so small that the planned feature
    # change is below adaptive_noise_margin x the window's contour noise on k features
    # (0 disables: noise_floor_gain). "constant": the paper's alpha every step.
    step_policy: str = "adaptive"
    adaptive_gain_max: float = 1.0
    adaptive_increase: float = 1.5
    adaptive_decrease: float = 0.5
    adaptive_accept: float = 0.25
    adaptive_noise_margin: float = 2.0
    local_target_threshold: float = 0.8  # epsilon of Algorithm 1
    local_target_eta_max: int = 1000  # cap on eta in Algorithm 1 (not in the paper)
    local_target_norm: str = "l2"  # Psi of Algorithm 1: "l2" (energy) or "l1" (paper)
    tikhonov: float = 0.01  # lambda
    fourier_order: int = 1  # N of the Fourier baseline (paper: first order, 6 features)
    broyden_gain: float = 0.5  # beta, pca-broyden only
    period: float = 1.0 / 30.0  # servo period, seconds (one camera frame at 30 fps)
    latency: float = 1e-3  # s from contour sampling to the new pose command
    init_translation_fraction: float = 0.05  # initial motions: +- this x object length
    init_rotation_deg: float = 5.0  # initial motions: +- this, degrees
    pseudo_inverse_rcond: float = 0.01  # pinv(L_hat) drops singular values < this x largest
    normalize_motions: bool = True  # estimate in units of the initial motion amplitudes
    motion_limit_factor: float = 1.0  # per-iteration motion <= this x init amplitudes
    # Anti-windup (not in the paper; issue 27): each servo step starts from the last
    # command, its lead on the measured pose bounded by this x the init amplitudes (the
    # lead's direction kept). .inf: none, the default (the command integrates its steps).
    max_lead: float = np.inf
    # Persistent excitation (not in the paper): each servo motion gets a seeded random
    # component uniform in +- this x the init amplitudes (0: off, the paper).
    excitation: float = 0.0
    ase_threshold: float = 1.0  # pixels, termination
    # "paper": ASE_i < threshold and ASE_{i+1} >= ASE_i on every frame. "robust" (the
    # default, not in the paper): the frame gate withholds missing, repeated and outlier
    # frames (systems.frame_gate), the rule is applied to the median of the last
    # termination_median ASE values, and the frame that meets it must itself be below
    # the threshold (a confirmation).
    termination: str = "robust"
    termination_median: int = 3
    # Beyond the ASE (an average, which a contour with a wrong end can meet): the largest
    # distance (px) a sample may lie from its target sample for the termination to be met
    # (either rule). None: the sensor's measured bound (``Projected`` / ``Rendered``
    # ``max_sample_error_px``); .inf: none (the paper profile).
    max_sample_error_px: float | None = None
    # RGB-D (issue 27): the RMS depth difference (mm) of the contour from the target's for
    # the termination to be met (either rule; the image's (u, v) can meet the ASE with the
    # object millimetres nearer or further). None: no bound (the paper profile, and the
    # default until a threshold is measured); a 2-D contour has no depths to bound.
    max_depth_error_mm: float | None = None
    # Every profile: converged only with the robot where its command is, within this
    # fraction of the initial motion amplitudes (translation and rotation apart). Met
    # while the robot lags, the servo holds the pose the robot was at when the contour met
    # it (SETTLING) and confirms there, once the robot has arrived; after settle_frames
    # frames without arriving it servos on.
    settle_lag: float = 0.1
    settle_frames: int = 30
    # Frame gate (robust only): an ASE above outlier_ratio x the recent median +
    # outlier_floor_px is an outlier, withheld, unless outlier_run came in a row.
    outlier_ratio: float = 2.0
    outlier_floor_px: float = 2.0
    outlier_run: int = 3
    # LOST (the run ends) after this many frames in a row without a usable contour.
    lost_frames: int = 30
    # Hidden samples (issue 27; a sensor marks a sample it cannot see NaN: an occluder in
    # front of it, outside the image). "hold" (the default, the paper's): such a frame is
    # no contour, the servo holds. "complete" (PCA methods): the hidden samples are filled
    # from the receding window's PCA model fitted on the visible ones
    # (systems/occlusion.py) and the termination's ASE, largest sample and depth errors
    # count the visible samples only; a frame with fewer than min_visible_fraction of its
    # samples visible is OCCLUDED (held; LOST after lost_frames in a row).
    occlusion: str = "hold"
    min_visible_fraction: float = 0.5
    hold_on_convergence: bool = True  # hold the pose once the termination is met
    # STALLED (and hold) when the best ASE has not improved by stall_tolerance (relative)
    # for stall_iterations servo iterations after the initialisation (0 disables).
    stall_iterations: int = 300
    stall_tolerance: float = 0.01
    # Recovery (not in the paper): when the stall detector fires, a fresh burst of M
    # seeded random motions rebuilds the window, up to this many times; then STALLED.
    recoveries: int = 2

    RANGES: ClassVar[dict[str, Range]] = {
        "num_samples": Range(3, MAX_SAMPLES, "more samples than a camera's outline carries"),
        "window_size": Range(1, 100, "a receding window; M + 1 contours of 2K coordinates"),
        "num_features": Range(1, 100, "k <= M: the window of M + 1 contours has M components"),
        "gain": Range(0, 10, "alpha", open_low=True),
        "depth_weight": Range(0, 1e5, "px per m of depth", open_low=True),
        "adaptive_gain_max": Range(0, 10, "alpha's ceiling", open_low=True),
        "local_target_eta_max": Range(1, 1e6, "the cap of Algorithm 1's scan"),
        "tikhonov": Range(0, 1e6, "lambda, in units of the initial amplitudes squared"),
        "fourier_order": Range(1, 20, "6 features per order"),
        "period": Range(1e-3, 1.0, "one camera frame"),
        "init_translation_fraction": Range(0, 1, "of the object length", open_low=True),
        "init_rotation_deg": Range(0, 90, "degrees", open_low=True),
        "excitation": Range(0, 10, "x the initial amplitudes"),
        "motion_limit_factor": Range(0, np.inf, "x the initial amplitudes (.inf: none)",
                                     open_low=True),
        "max_lead": Range(0, np.inf, "x the initial amplitudes (.inf: none)", open_low=True),
        "ase_threshold": Range(0, 1000, "pixels", open_low=True),
        "termination_median": Range(1, 100, "frames"),
        "max_sample_error_px": Range(0, np.inf, "px (.inf: no bound)", open_low=True),
        "max_depth_error_mm": Range(0, 1e3, "mm RMS (None: no bound)", open_low=True),
        "settle_lag": Range(0, 100, "x the initial amplitudes", open_low=True),
        "settle_frames": Range(1, 10000, "frames"),
        "outlier_run": Range(1, 100, "frames"),
        "lost_frames": Range(1, 10000, "frames"),
        "min_visible_fraction": Range(0, 1, "of the K samples", open_low=True),
        "stall_iterations": Range(0, 100000, "iterations (0: off)"),
        "recoveries": Range(0, 100, "bursts"),
    }

    def problems(self) -> list[str]:
        """What is wrong with these values (empty when they are valid)."""
        floats = {f.name: getattr(self, f.name) for f in fields(self)
                  if f.type is float and f.name not in ("motion_limit_factor", "max_lead")}
        problems = [f"{name} must be finite, got {value}" for name, value in floats.items()
                    if not np.isfinite(value)]
        problems += range_problems(self, "servo.")
        if self.num_features > self.window_size:
            problems.append(f"num_features k = {self.num_features} needs a window of M >= k "
                            f"contour differences (window_size M = {self.window_size})")
        if problems:
            return problems
        checks = [
            (self.num_samples >= 3, f"num_samples K must be >= 3, got {self.num_samples}"),
            (self.window_size >= 1, f"window_size M must be >= 1, got {self.window_size}"),
            (1 <= self.num_features <= 2 * self.num_samples,
             f"num_features k must be in [1, 2K], got {self.num_features}"),
            (self.gain > 0, f"gain alpha must be > 0, got {self.gain}"),
            (0 <= self.local_target_threshold <= 1,
             f"local_target_threshold epsilon must be in [0, 1], got "
             f"{self.local_target_threshold}"),
            (self.local_target_eta_max >= 1,
             f"local_target_eta_max must be >= 1, got {self.local_target_eta_max}"),
            (self.tikhonov >= 0, f"tikhonov lambda must be >= 0, got {self.tikhonov}"),
            (self.local_target_norm in PSI_NORMS,
             f"local_target_norm must be one of {PSI_NORMS}, got {self.local_target_norm!r}"),
            (self.fourier_order >= 1, f"fourier_order must be >= 1, got {self.fourier_order}"),
            (0 <= self.broyden_gain <= 1, f"broyden_gain beta must be in [0, 1], got "
                                          f"{self.broyden_gain}"),
            (self.period > 0, f"period must be > 0 s, got {self.period}"),
            (0 < self.latency < self.period, f"latency must be in (0, period) s, got "
                                             f"{self.latency}"),
            (self.init_translation_fraction > 0 and self.init_rotation_deg > 0,
             "initial motion amplitudes must be > 0"),
            (0 <= self.pseudo_inverse_rcond < 1,
             f"pseudo_inverse_rcond must be in [0, 1), got {self.pseudo_inverse_rcond}"),
            (self.ase_threshold > 0, "ase_threshold must be > 0 pixels"),
            (self.motion_limit_factor > 0, "motion_limit_factor must be > 0 (.inf disables)"),
            (self.max_lead > 0, "max_lead must be > 0 (.inf disables)"),
            (self.excitation >= 0, f"excitation must be >= 0, got {self.excitation}"),
            (self.stall_iterations >= 0, "stall_iterations must be >= 0 (0 disables)"),
            (0 < self.stall_tolerance < 1, "stall_tolerance must be in (0, 1)"),
            (self.step_policy in STEP_POLICIES,
             f"step_policy must be one of {STEP_POLICIES}, got {self.step_policy!r}"),
            (self.control in CONTROLS,
             f"control must be one of {CONTROLS}, got {self.control!r}"),
            (self.step_policy != "adaptive" or self.gain <= self.adaptive_gain_max,
             f"gain alpha {self.gain:g} is above adaptive_gain_max "
             f"{self.adaptive_gain_max:g}, the adaptive step policy's largest alpha: lower "
             "the gain, raise servo.adaptive_gain_max or use step_policy constant"),
            (0.0 < self.adaptive_gain_max <= 10.0,
             f"adaptive_gain_max must be in (0, 10], got {self.adaptive_gain_max:g}"),
            (self.adaptive_increase >= 1.0 and 0.0 < self.adaptive_decrease <= 1.0,
             "adaptive_increase must be >= 1 and adaptive_decrease in (0, 1]"),
            (0.0 <= self.adaptive_accept <= 1.0, "adaptive_accept must be in [0, 1]"),
            (self.adaptive_noise_margin >= 0.0, "adaptive_noise_margin must be >= 0"),
            (self.termination in TERMINATIONS,
             f"termination must be one of {TERMINATIONS}, got {self.termination!r}"),
            (self.termination_median >= 1, "termination_median must be >= 1"),
            (self.outlier_ratio >= 1, "outlier_ratio must be >= 1"),
            (self.outlier_floor_px >= 0, "outlier_floor_px must be >= 0"),
            (self.outlier_run >= 1, "outlier_run must be >= 1"),

            (self.motion_dimension in POSE_SPACES,
             f"motion_dimension m must be one of {sorted(POSE_SPACES)} (planar, spatial), "
             f"got {self.motion_dimension}"),
            (self.contour in CONTOURS,
             f"contour must be one of {CONTOURS}, got {self.contour!r}"),
            (self.lost_frames >= 1, "lost_frames must be >= 1"),
            (self.occlusion in OCCLUSIONS,
             f"occlusion must be one of {OCCLUSIONS}, got {self.occlusion!r}"),
            (self.recoveries >= 0, "recoveries must be >= 0"),
            (self.num_samples <= MAX_SAMPLES,
             f"num_samples K must be <= {MAX_SAMPLES}, got {self.num_samples}"),
        ]
        return [message for ok, message in checks if not ok] + self._dof_problems()

    def _dof_problems(self) -> list[str]:
        if self.dofs is None or self.motion_dimension not in POSE_SPACES:
            return []
        names = self.pose_space.dof_names
        unknown = [name for name in self.dofs if name not in names]
        if unknown or not self.dofs or len(set(self.dofs)) != len(self.dofs):
            what = f"unknown {unknown}" if unknown else "empty" if not self.dofs else \
                f"repeated {sorted({n for n in self.dofs if list(self.dofs).count(n) > 1})}"
            return [f"servo.dofs must be distinct names among {list(names)} (the "
                    f"{self.pose_space.name} servo's), at least one; got {list(self.dofs)}: "
                    f"{what}"]
        return []

    @property
    def commanded_dofs(self) -> list[str]:
        """The names of the DoFs the servo commands (all of its pose space's by default)."""
        names = self.pose_space.dof_names
        return list(names) if self.dofs is None else [n for n in names if n in self.dofs]

    @property
    def dof_mask(self) -> np.ndarray:
        """Which of the m motion DoFs the servo commands (bool, in the pose space's order)."""
        return np.array([name in self.commanded_dofs for name in self.pose_space.dof_names])

    def validate(self) -> None:
        """Raise ValueError with a readable one-line message for an impossible configuration."""
        problems = self.problems()
        if problems:
            raise ValueError("invalid servo configuration: " + "; ".join(problems))

    def validated_copy(self) -> "ServoConfig":
        """A copy a stage keeps (validated now, unaffected by later edits of this one)."""
        self.validate()
        return copy.copy(self)

    @property
    def rgbd(self) -> bool:
        """Whether the contour is RGB-D (each sample's depth after the 2K pixel coordinates)."""
        return self.contour == "rgbd"

    @property
    def coordinates_per_sample(self) -> int:
        """2 for a 2-D contour (u, v), 3 for an RGB-D one (u, v, weighted depth)."""
        return 3 if self.rgbd else 2

    @property
    def contour_size(self) -> int:
        """The contour vector's length: 2K, or 3K for an RGB-D contour."""
        return self.coordinates_per_sample * self.num_samples

    @property
    def pose_space(self) -> PoseSpace:
        """The poses and motions of m = ``motion_dimension`` (``systems.pose_space``)."""
        return pose_space(self.motion_dimension)

    def motion_amplitudes(self, object_length: float) -> np.ndarray:
        """The initial random motions' amplitudes per DoF: (a_t, a_t, a_theta) planar,
        (a_t, a_t, a_t, a_theta, a_theta, a_theta) spatial; m and rad. They also scale the
        estimator's motions, the motion limit and the baselines' step."""
        if not (np.isfinite(object_length) and object_length > 0):
            raise ValueError(f"object length must be finite and > 0 m, got {object_length}")
        translation = self.init_translation_fraction * object_length
        return self.pose_space.amplitudes(translation, np.radians(self.init_rotation_deg))

    @property
    def normalized_step(self) -> float:
        """The baselines' step, in units of the initial motion amplitudes: alpha x the
        object length (the paper's comparisons normalise the control and multiply by
        alpha = 0.01 on a unit-length cable), i.e. alpha / init_translation_fraction;
        a rotation of init_rotation_deg counts like a translation of
        init_translation_fraction x length."""
        return self.gain / self.init_translation_fraction
