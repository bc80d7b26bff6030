"""When a servo run ends: the paper's termination rule, our robust one, the bound on the
largest sample error, the robot's lag, the stall detector, and rest (a servo whose motion
vanished).

The paper (Sect. 6): terminated at iteration i+1 when ASE_i < 1 px and ASE_{i+1} >= ASE_i.
Beyond the paper: the same rule on medians, confirmed (``robust_termination_met``); the
largest sample error bounded too (``contour_converged``: an average hides a wrong end);
the robot where its command is (``settled``), and the stall detector (``stall_met``), which
ends a run that never gets below the threshold. ASE is
``systems.contour_window.average_sample_error``.
"""

from __future__ import annotations

import numpy as np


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


#: A servo motion below this fraction of the initial amplitudes (every coordinate) is rest.
REST = 1e-9


def at_rest(motion: np.ndarray, amplitudes: np.ndarray) -> bool:
    """Whether a motion is no motion at all (a fixed point of the control law): below
    ``REST`` x the initial amplitudes in every coordinate."""
    return bool(np.all(np.abs(motion) <= REST * amplitudes))


def contour_converged(ase: float, max_sample_error: float, threshold: float,
                      max_sample_bound: float, depth_error: float = np.nan,
                      depth_bound: float = np.inf) -> bool:
    """Whether a contour is on its target: its ASE below the threshold, its largest
    sample error within the bound (.inf: the paper's ASE alone) and, an RGB-D contour's,
    its RMS depth difference (m) within ``depth_bound`` (``depths_within``)."""
    return bool(ase < threshold and max_sample_error <= max_sample_bound and
                depths_within(depth_error, depth_bound))


def depths_within(depth_error: float, bound: float) -> bool:
    """An RGB-D contour's RMS depth difference (m) within ``bound`` (.inf: no bound); a
    2-D contour's (NaN: it has no depths) always is."""
    return bool(not np.isfinite(depth_error) or depth_error <= bound)


def settled(lag: np.ndarray, bound: np.ndarray) -> bool:
    """Whether the robot is where its command is: its lag (translation m, rotation rad)
    within ``bound`` in both; an unknown lag (NaN: no measured pose) does not hold a run."""
    lag = np.asarray(lag, dtype=float)
    return bool(np.all(np.isnan(lag)) or np.all(lag <= bound))


#: A robot whose lag from a held command changes by less than this fraction of the lag
#: bound in a frame has stopped (3.75 mm/s for the 50 cm cable).
AT_REST_FRACTION = 0.05


def robot_at_rest(previous_lag: np.ndarray, lag: np.ndarray, bound: np.ndarray) -> bool:
    """Whether a robot held at one command has stopped: its lag (translation m, rotation
    rad) changed by at most ``AT_REST_FRACTION`` x ``bound`` since the previous frame;
    unknown lags (NaN) say nothing (False)."""
    change = np.abs(np.asarray(lag, dtype=float) - np.asarray(previous_lag, dtype=float))
    return bool(np.all(np.isfinite(change)) and np.all(change <= AT_REST_FRACTION * bound))


def noise_allowance(num_samples: int, sigma: float, quantile: float = 0.95) -> float:
    """How far (px) white Gaussian contour noise of ``sigma`` per coordinate puts the
    farthest of K samples from where it should be, at ``quantile``: each sample's
    distance is Rayleigh(sigma), so P(max < x) = (1 - exp(-x^2 / 2 sigma^2))^K. Added to a
    sensor's bound on the largest sample error when the scenario adds noise."""
    if sigma <= 0:
        return 0.0
    return float(sigma * np.sqrt(-2.0 * np.log(1.0 - quantile ** (1.0 / num_samples))))
