"""Hidden samples: a contour seen in part (issue 27, beyond the paper).

A sensor that cannot see some samples of a contour (hidden by an occluder, by the robot,
outside the image) marks them NaN, the rest of the contour as seen; every coordinate of a
hidden sample (u, v, and an RGB-D contour's depth) is NaN. The paper's loop has no use
for such a frame (``servo.occlusion: hold``, the default: any NaN is "no contour", the
servo holds). With ``servo.occlusion: complete`` this stage, first in the servo, fills
the hidden samples from the receding window's own model of the contour: its PCA mean
``c_bar`` and basis ``U`` (``systems.pca_feature``, the same window the feature and the
interaction matrix come from), fitted on the visible coordinates by least squares
(``complete_contour``). The completed contour's feature is then the least-squares
feature of the visible samples (the normal equations make ``U^T (c - c_bar)`` the fitted
coefficients), so the hidden samples enter the servo as the window's model, never as
seen: the ASE, the largest sample error and the depth error of the termination count the
visible samples only (``systems.contour_window.average_sample_error``'s ``visible``).

A frame is OCCLUDED (withheld, the servo holds) when fewer than
``servo.min_visible_fraction`` of its samples are visible, or the window has no model yet
(no contour before), or the fit is not determined (fewer visible coordinates than twice
the window's rank).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from systems.servo_config import ServoConfig

#: Ridge of the fit, relative to the basis' unit columns: a direction the visible rows
#: hardly see (a singular value of U's visible rows below ~1e-2) is taken as the mean's.
COMPLETION_RIDGE = 1e-4


def visible_samples(contour: np.ndarray, num_samples: int) -> np.ndarray:
    """Which of the K samples a contour (per-sample coordinates first u, v, then an RGB-D
    contour's depths) shows: every coordinate of the sample finite."""
    contour = np.asarray(contour, dtype=float)
    per_sample = contour.size // num_samples
    uv = contour[:2 * num_samples].reshape(num_samples, 2)
    seen = np.all(np.isfinite(uv), axis=1)
    if per_sample == 3:
        seen &= np.isfinite(contour[2 * num_samples:])
    return seen


def sample_rows(visible: np.ndarray, per_sample: int) -> np.ndarray:
    """The contour vector's rows of the samples ``visible`` marks (u, v interleaved, then
    the depths of an RGB-D contour)."""
    visible = np.asarray(visible, dtype=bool)
    rows = np.repeat(visible, 2)
    return np.concatenate([rows, visible]) if per_sample == 3 else rows


def complete_contour(contour: np.ndarray, visible: np.ndarray, mean: np.ndarray,
                     basis: np.ndarray) -> np.ndarray | None:
    """The contour with its hidden samples filled from the model ``mean`` + ``basis`` a,
    a fitted to the visible rows (ridge ``COMPLETION_RIDGE``); the visible rows
    unchanged. ``basis``' zero columns (beyond the window's rank) are left out. None when
    the fit is not determined (fewer visible rows than twice the model's rank)."""
    contour = np.asarray(contour, dtype=float)
    per_sample = contour.size // visible.size
    rows = sample_rows(visible, per_sample)
    columns = basis[:, np.any(basis != 0.0, axis=0)]
    if np.count_nonzero(rows) < max(2 * columns.shape[1], 2):
        return None
    completed = contour.copy()
    if columns.shape[1]:
        seen = columns[rows]
        coefficients = np.linalg.solve(seen.T @ seen + COMPLETION_RIDGE * np.eye(
            columns.shape[1]), seen.T @ (contour[rows] - mean[rows]))
        completed[~rows] = mean[~rows] + columns[~rows] @ coefficients
    else:  # one contour so far: its hidden samples as they were
        completed[~rows] = mean[~rows]
    return completed


class ContourCompletion(LeafSystem):
    """Fills a contour's hidden samples from the PCA window's model (see the module).

    .. pydrake_system::

        name: ContourCompletion
        input_ports:
        - contour
        - mean_contour
        - window_basis
        - window_count
        output_ports:
        - contour
        - visibility

    ``contour`` in: the sensor's (hidden samples NaN); ``mean_contour``, ``window_basis``,
    ``window_count``: the ``PcaFeature``'s (state outputs: no algebraic loop). ``contour``
    out: the completed contour, or NaN (withheld) when the frame has no visible sample
    (the sensor's "no contour": MISSING) or is occluded (see the module); ``visibility``
    (K): 1 for each sample seen, 0 for each hidden one (direct feedthrough both).
    """

    def __init__(self, config: ServoConfig):
        super().__init__()
        config = config.validated_copy()
        self._K, self._per_sample = config.num_samples, config.coordinates_per_sample
        self._min_visible = config.min_visible_fraction
        n_coords = config.contour_size
        columns = n_coords if config.local_target_norm == "l1" else min(
            n_coords, config.window_size + 1)
        self._columns = columns
        self._contour_port = self.DeclareVectorInputPort("contour", n_coords)
        self._mean_port = self.DeclareVectorInputPort("mean_contour", n_coords)
        self._basis_port = self.DeclareVectorInputPort("window_basis", n_coords * columns)
        self._count_port = self.DeclareVectorInputPort("window_count", 1)
        inputs = {self.get_input_port(j).ticket() for j in range(self.num_input_ports())}
        self._out_port = self.DeclareVectorOutputPort("contour", n_coords, self._calc,
                                                      inputs)
        self._visibility_port = self.DeclareVectorOutputPort(
            "visibility", config.num_samples, self._calc_visibility,
            {self._contour_port.ticket()})

    def get_contour_input_port(self):
        return self._contour_port

    def get_mean_contour_input_port(self):
        return self._mean_port

    def get_window_basis_input_port(self):
        return self._basis_port

    def get_window_count_input_port(self):
        return self._count_port

    def get_contour_output_port(self):
        return self._out_port

    def get_visibility_output_port(self):
        return self._visibility_port

    def _visible(self, context) -> np.ndarray:
        contour = np.asarray(self._contour_port.Eval(context), dtype=float)
        if contour.size != self._per_sample * self._K:
            raise ValueError(f"contour must have {self._per_sample * self._K} entries, got "
                             f"{contour.size}")
        return visible_samples(contour, self._K)

    def _calc_visibility(self, context, output):
        output.SetFromVector(self._visible(context).astype(float))

    def _calc(self, context, output):
        contour = np.asarray(self._contour_port.Eval(context), dtype=float)
        visible = self._visible(context)
        completed = None
        if visible.all():
            completed = contour
        elif np.mean(visible) >= self._min_visible and self._count_port.Eval(context)[0] >= 1:
            basis = np.asarray(self._basis_port.Eval(context)).reshape(
                self._columns, -1).T
            completed = complete_contour(contour, visible,
                                         np.asarray(self._mean_port.Eval(context)), basis)
        output.SetFromVector(np.full(contour.size, np.nan) if completed is None
                             else completed)


def seen_target(target: np.ndarray, visible: np.ndarray, mean: np.ndarray,
                basis: np.ndarray, per_sample: int) -> np.ndarray:
    """The target as a window's model (``mean`` + ``basis``) sees it where a contour's
    samples are hidden: its hidden samples completed from its ``visible`` ones, as the
    contour's were (``complete_contour``), so that feature errors compare like with like;
    the target itself where the fit is not determined."""
    rows = sample_rows(visible, per_sample)
    completed = complete_contour(np.where(rows, target, np.nan), visible, mean, basis)
    return target if completed is None else completed
