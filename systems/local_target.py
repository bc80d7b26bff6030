"""Algorithm 1 of the paper (Sect. 4.2): the local target s*_i.

Reading (the paper writes ``s^p = U_i c*_i``): we use ``s^p = U_i^T (c*_i - c_bar_i)``,
consistent with eqs. (5) and (s_S), so that its first k entries are exactly ``s*_i``.
The ratio Psi is, by default, the share of squared projections (``norm="l2"``); the
paper's L1 ratio (``"l1"``) depends on the (arbitrary) basis the PCA returns for the
null space of the window, and measured here it makes the local target collapse onto
the current contour for the cable (docs/design.md). The loop stops at the first eta
with Psi_eta >= epsilon or Psi_eta < Psi_{eta-1}; since Psi may also rise forever
towards a limit below epsilon, it is capped at ``eta_max`` (then eta_max is used, i.e.
the target closest to the current contour that was tried).

``local_target`` is the servo's (a few inner products per eta);
``local_target_reference`` the literal full-basis scan it is tested against.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from systems.servo_config import PSI_NORMS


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
