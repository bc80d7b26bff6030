"""The receding window of the M+1 latest contours, shared by every feature stage.

``Gamma_i = [c_{i-M} ... c_i]`` (paper eq. 12) lives in the Context's discrete
state and is updated by a periodic event at the servo's sampling instants. A
contour with NaN or infinite coordinates is how a sensor says "no contour this
frame": it is skipped (the window is kept) and ``contour_valid`` says 0, so the
controller holds. Feature stages (PCA, and the Fourier and image-moment
baselines) derive from ``ContourWindow`` and add their own outputs.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


def average_sample_error(contour: np.ndarray, target: np.ndarray,
                         num_samples: int | None = None,
                         visible: np.ndarray | None = None) -> float:
    """ASE = ||c - c*||_2 / 2K (paper eq. ASE), pixels, on the (u, v) part of the contours
    (their first 2K entries, K = ``num_samples``; all of them when None): an RGB-D
    contour's depths are not in it. The frame gate's and the controller's measure of a
    contour against the target. ``visible`` (K bools; None: all): the samples seen (a
    contour seen in part, ``systems.occlusion``), on which the norm is taken and scaled
    to the whole contour's, ||c_V - c*_V|| / 2 sqrt(K K_V) (the same value when each
    sample's error is the same)."""
    n = contour.size if num_samples is None else 2 * num_samples
    if visible is None or np.all(visible):
        return float(np.linalg.norm(contour[:n] - target[:n]) / n)
    rows = np.repeat(np.asarray(visible, dtype=bool), 2)
    if not rows.any():
        return float("nan")
    return float(np.linalg.norm(contour[:n][rows] - target[:n][rows])
                 / np.sqrt(n * np.count_nonzero(rows)))


def sample_errors(contour: np.ndarray, target: np.ndarray, num_samples: int) -> np.ndarray:
    """Each sample's distance (px) from its target sample, on the (u, v) part of the
    contours (K values): what the ASE averages, and the largest of which a user sees as a
    wrong end."""
    n = 2 * num_samples
    return np.linalg.norm((contour[:n] - target[:n]).reshape(num_samples, 2), axis=1)


def depth_error(contour: np.ndarray, target: np.ndarray, num_samples: int,
                weight: float, visible: np.ndarray | None = None) -> float:
    """The RMS depth difference (m) of an RGB-D contour from its target: their depth parts
    (the entries after the first 2K, each a depth times ``weight`` px per m), per sample
    (of the ``visible`` ones; None: all); NaN for 2-D contours (no depths)."""
    n = 2 * num_samples
    if contour.size <= n:
        return float("nan")
    seen = slice(None) if visible is None else np.asarray(visible, dtype=bool)
    difference = (contour[n:] - target[n:])[seen]
    return float(np.linalg.norm(difference) / np.sqrt(difference.size) / weight)


def check_contour(contour: np.ndarray, num_samples: int, per_sample: int = 2) -> bool:
    """Whether ``contour`` is usable; raise a readable error if it is not a c of
    ``per_sample`` x K entries at all (2: u, v; 3: and the weighted depths).

    A contour with NaN or infinite coordinates is how sensors say "no contour this
    frame" (object lost, contour rejected): it is not an error, it is skipped.
    """
    if contour.shape != (per_sample * num_samples,):
        layout = "[u1, v1, ..., uK, vK]" + (", d1, ..., dK" if per_sample == 3 else "")
        raise ValueError(
            f"contour must have {per_sample}K = {per_sample * num_samples} entries {layout}, "
            f"got shape {contour.shape}")
    return bool(np.all(np.isfinite(contour)))


class ContourWindow(LeafSystem):
    """Base of the feature stages: the contour input and the window state.

    Input ``contour`` (2K; 3K with ``per_sample`` 3, an RGB-D contour). Outputs
    ``latest_contour`` c_i (the same size, NaN before the
    first sample), ``window_count`` (0 ... M+1) and ``contour_valid`` (1 if the
    last sampled contour entered the window, 0 if it was skipped).
    """

    def __init__(self, num_samples: int, window_size: int, period: float,
                 per_sample: int = 2):
        super().__init__()
        if num_samples < 2 or window_size < 1:
            raise ValueError("a contour window needs K >= 2 samples and M >= 1")
        if period <= 0:
            raise ValueError(f"servo period must be positive, got {period}")
        self._K, self._M, self._per_sample = num_samples, window_size, per_sample
        self._n = n_coords = per_sample * num_samples
        self._contour_port = self.DeclareVectorInputPort("contour", n_coords)
        self._window_state = self.DeclareDiscreteState(n_coords * (window_size + 1))
        self._count_state = self.DeclareDiscreteState(1)
        self._valid_state = self.DeclareDiscreteState([0.0])
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._sample)
        self._window_tickets = {self.discrete_state_ticket(self._window_state),
                                self.discrete_state_ticket(self._count_state)}
        self._latest_port = self.DeclareVectorOutputPort(
            "latest_contour", n_coords, self._calc_latest, self._window_tickets)
        self._count_port = self.DeclareVectorOutputPort(
            "window_count", 1, self._calc_count, self._window_tickets)
        self._valid_port = self.DeclareStateOutputPort("contour_valid", self._valid_state)

    def get_contour_input_port(self):
        return self._contour_port

    def get_latest_contour_output_port(self):
        return self._latest_port

    def get_window_count_output_port(self):
        return self._count_port

    def get_contour_valid_output_port(self):
        return self._valid_port

    def window(self, context) -> np.ndarray:
        """The filled part of Gamma_i (2K x count), oldest contour first."""
        count = self.window_count(context)
        flat = context.get_discrete_state(self._window_state).get_value()
        columns = flat.reshape(self._M + 1, self._n).T
        return columns[:, self._M + 1 - count:]

    def window_count(self, context) -> int:
        return int(context.get_discrete_state(self._count_state).get_value()[0])

    def _sample(self, context, discrete_state):
        contour = np.asarray(self._contour_port.Eval(context), dtype=float)
        valid = check_contour(contour, self._K, self._per_sample)
        discrete_state.get_mutable_vector(self._valid_state).SetFromVector([float(valid)])
        if not valid:  # keep the window as it is: the servo holds until contours return
            return
        rows = context.get_discrete_state(self._window_state).get_value().reshape(
            self._M + 1, self._n)
        shifted = np.vstack([rows[1:], contour[None, :]])
        discrete_state.get_mutable_vector(self._window_state).SetFromVector(shifted.ravel())
        count = min(self.window_count(context) + 1, self._M + 1)
        discrete_state.get_mutable_vector(self._count_state).SetFromVector([count])

    def _calc_latest(self, context, output: BasicVector):
        if self.window_count(context) == 0:
            output.SetFromVector(np.full(self._n, np.nan))
            return
        output.SetFromVector(self.window(context)[:, -1])

    def _calc_count(self, context, output: BasicVector):
        output.SetFromVector([self.window_count(context)])
