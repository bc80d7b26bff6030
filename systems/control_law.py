"""The servo's motions: the paper's control laws (Sect. 4.4, eqs. one-step-ctrl and
one-step-ctrl-inv), the baselines' normalised law (Sect. 5), the initial and recovery
motions, persistent excitation, the motion limit, and the adaptive step policy (beyond
the paper). Pure numpy functions; the ``ServoController`` composes them.
"""

from __future__ import annotations

import numpy as np

from systems.servo_config import ServoConfig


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


def initialization_motions(seed: int, window_size: int, amplitudes) -> np.ndarray:
    """M seeded random motions (M x m): uniform in +- the amplitudes per DoF (planar:
    a_t, a_t, a_theta; spatial: a_t x 3, a_theta x 3)."""
    amplitudes = np.asarray(amplitudes, dtype=float)
    if np.any(amplitudes < 0):
        raise ValueError("initialisation motion amplitudes must be >= 0")
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, size=(window_size, amplitudes.size)) * amplitudes


def recovery_motion(seed: int, attempt: int, j: int, amplitudes: np.ndarray) -> np.ndarray:
    """The j-th of the M motions of recovery ``attempt`` (1, 2, ...): uniform in +- the
    initial amplitudes, like the initialisation, seeded by (seed, attempt, j)."""
    rng = np.random.default_rng([seed, 7919, attempt, j])
    return amplitudes * rng.uniform(-1.0, 1.0, amplitudes.size)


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
