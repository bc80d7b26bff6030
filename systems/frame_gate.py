"""Frame gate: which camera frames the servo may learn from (beyond the paper).

The paper uses every frame. A real camera also delivers the same frame twice, a
garbage frame now and then, or nothing; any of these fed to the receding window
corrupts the interaction matrix, and fed to the termination rule
(ASE_{i+1} >= ASE_i) ends the run as "converged" on a duplicate or a glitch.
The gate sits first in the servo subdiagram and passes a frame on unchanged or
withholds it (NaN: the windows skip the instant and the controller holds the
pose). Its verdict per frame (``FrameVerdict``):

* MISSING: the sensor sent no contour (NaN or infinite coordinates);
* OCCLUDED: part of it, too little to servo on (``systems.occlusion``: the frame withheld
  though the ``visibility`` input shows visible samples);
* DUPLICATE: the contour equals the previous frame's bit for bit (a camera that
  delivers the same frame twice, or forever: no new measurement of the pose just
  reached; a servo at rest is told apart by the controller, which then terminates
  or recovers and so never waits for a new frame);
* OUTLIER: its ASE (eq. ASE, against the target) jumps above ``outlier_ratio`` x
  the median of the last ``GATE_HISTORY`` accepted frames' ASE + ``outlier_floor_px``;
  after ``outlier_run`` outliers in a row the new level is accepted (the scene
  changed, e.g. the camera was nudged: holding forever would deadlock);
* NEW: passed on.

With ``termination: paper`` no frame is an outlier and the paper's loop uses every
frame it gets, repeated ones too, but one: a frame that repeats the previous one after
a step the camera should have seen (the controller's ``expects_change``) is a camera that
did not respond, no measurement, withheld under either rule (a frozen camera would
otherwise meet the paper's ASE_{i+1} >= ASE_i at once, or fill the window with one
contour paired with different poses). The controller tells a scene at rest from a frozen
camera by the verdict (``last_verdict``) and its own last step. The Context holds the previous
frame, the accepted ASE history, the outlier run and the counts of each verdict.
"""

from __future__ import annotations

import enum

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from systems._framework import object_cache_producer
from systems.contour_window import average_sample_error
from systems.servo_config import ServoConfig

GATE_HISTORY = 5


class FrameVerdict(enum.IntEnum):
    NEW = 0
    MISSING = 1
    DUPLICATE = 2
    OUTLIER = 3
    OCCLUDED = 4


def judge_frame(contour: np.ndarray, previous: np.ndarray, ase: float,
                history: np.ndarray, outlier_run: int, config: ServoConfig,
                visible: np.ndarray | None = None) -> FrameVerdict:
    """The verdict on one frame (see the module), a pure function: ``ase`` its ASE
    against the target, ``previous`` the last frame received (NaN before any),
    ``history`` the accepted frames' ASE (NaN padded), ``outlier_run`` the outliers just
    before this frame, ``visible`` which samples the sensor saw (None: all or none)."""
    if not np.all(np.isfinite(contour)):
        seen = visible is not None and np.any(visible)
        return FrameVerdict.OCCLUDED if seen else FrameVerdict.MISSING
    if np.array_equal(contour, previous):
        return FrameVerdict.DUPLICATE
    if config.termination == "paper":
        return FrameVerdict.NEW
    known = history[np.isfinite(history)]
    if known.size and outlier_run < config.outlier_run:
        limit = config.outlier_ratio * float(np.median(known)) + config.outlier_floor_px
        if ase > limit:
            return FrameVerdict.OUTLIER
    return FrameVerdict.NEW


class FrameGate(LeafSystem):
    """Withholds missing, repeated and outlier frames from the servo.

    .. pydrake_system::

        name: FrameGate
        input_ports:
        - contour
        - target_contour
        - expects_change (optional)
        - visibility (optional)
        output_ports:
        - contour
        - counts
        - last_verdict
        - visibility

    ``contour`` out is the frame (2K) when its verdict (``verdict()``) is NEW (or, in the
    paper's loop, DUPLICATE), else NaN
    (direct feedthrough: the frame is judged against the Context's previous frame and
    history, which the gate's own update at the same instant then advances, its ASE
    computed once for both); ``counts`` the frames
    judged so far per verdict (NEW, MISSING, DUPLICATE, OUTLIER, OCCLUDED); ``last_verdict`` the
    verdict of the last sampling instant (state: constant until the next one, for the
    controller deciding after it); ``visibility`` which samples of the last frame passed
    on the sensor saw (K: 1 seen, 0 hidden; all 1 while the optional input of the same name,
    ``systems.occlusion.ContourCompletion``'s, is not connected): the controller's ASE is
    on those, the window's latest contour's.
    """

    def __init__(self, config: ServoConfig):
        super().__init__()
        config = config.validated_copy()
        self._config = config
        n_coords = config.contour_size
        self._contour_port = self.DeclareVectorInputPort("contour", n_coords)
        self._target_port = self.DeclareVectorInputPort("target_contour", n_coords)
        # The controller's: the last step should change this frame (optional: no).
        self._expects_port = self.DeclareVectorInputPort("expects_change", 1)
        # The completion's (optional): which samples the sensor saw.
        self._visibility_port = self.DeclareVectorInputPort("visibility",
                                                            config.num_samples)
        self._previous_state = self.DeclareDiscreteState(np.full(n_coords, np.nan))
        self._history_state = self.DeclareDiscreteState(np.full(GATE_HISTORY, np.nan))
        self._outlier_run_state = self.DeclareDiscreteState(1)
        self._counts_state = self.DeclareDiscreteState(len(FrameVerdict))
        self._last_state = self.DeclareDiscreteState([float(FrameVerdict.MISSING)])
        self._seen_state = self.DeclareDiscreteState(np.ones(config.num_samples))
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, 0.0, self._advance)
        self._robust = config.termination == "robust"
        inputs = {self._contour_port.ticket(), self._target_port.ticket(),
                  self._visibility_port.ticket()}
        judged = inputs | {self.discrete_state_ticket(s) for s in (
            self._previous_state, self._history_state, self._outlier_run_state)}
        self._verdict_cache = self.DeclareCacheEntry(
            "verdict", object_cache_producer(self._calc_verdict_cache), judged)
        verdict = {self._verdict_cache.ticket()}
        self._out_port = self.DeclareVectorOutputPort(
            "contour", n_coords, self._calc_contour,
            verdict | {self._contour_port.ticket(), self._expects_port.ticket()})
        self._counts_port = self.DeclareStateOutputPort("counts", self._counts_state)
        self._last_port = self.DeclareStateOutputPort("last_verdict", self._last_state)
        self._seen_port = self.DeclareStateOutputPort("visibility", self._seen_state)

    def get_contour_input_port(self):
        return self._contour_port

    def get_target_contour_input_port(self):
        return self._target_port

    def get_expects_change_input_port(self):
        return self._expects_port

    def get_visibility_input_port(self):
        return self._visibility_port

    def get_contour_output_port(self):
        return self._out_port

    def get_visibility_output_port(self):
        return self._seen_port

    def get_counts_output_port(self):
        return self._counts_port

    def get_last_verdict_output_port(self):
        return self._last_port

    def verdict(self, context) -> FrameVerdict:
        """The verdict on the frame at the input now."""
        return self._verdict_cache.Eval(context)[0]

    def counts(self, context) -> dict[str, int]:
        values = context.get_discrete_state(self._counts_state).get_value()
        return {v.name.lower(): int(values[v]) for v in FrameVerdict}

    def _state(self, context, index) -> np.ndarray:
        return context.get_discrete_state(index).get_value()

    def _calc_verdict_cache(self, context, value):
        contour = np.asarray(self._contour_port.Eval(context), dtype=float)
        target = np.asarray(self._target_port.Eval(context), dtype=float)
        if contour.shape != target.shape:
            raise ValueError(f"contour must have {target.size} entries (the target's), got "
                             f"{contour.size}")
        # Once per frame: judge and history.
        visible = self._visible(context)
        ase = average_sample_error(contour, target, self._config.num_samples, visible)
        verdict = judge_frame(contour, self._state(context, self._previous_state), ase,
                              self._state(context, self._history_state),
                              int(self._state(context, self._outlier_run_state)[0]),
                              self._config, visible)
        value.set_value((verdict, ase))

    def _visible(self, context) -> np.ndarray | None:
        if not self._visibility_port.HasValue(context):
            return None
        return np.asarray(self._visibility_port.Eval(context)) > 0.5

    def _calc_contour(self, context, output: BasicVector):
        verdict = self.verdict(context)
        frozen = verdict == FrameVerdict.DUPLICATE and (self._robust or (
            self._expects_port.HasValue(context) and self._expects_port.Eval(context)[0] > 0.5))
        if verdict == FrameVerdict.NEW or (verdict == FrameVerdict.DUPLICATE and not frozen):
            output.SetFromVector(self._contour_port.Eval(context))
        else:
            output.SetFromVector(np.full(output.size(), np.nan))

    def _advance(self, context, discrete_state):
        verdict, ase = self._verdict_cache.Eval(context)
        contour = np.asarray(self._contour_port.Eval(context), dtype=float)
        counts = self._state(context, self._counts_state).copy()
        counts[verdict] += 1
        discrete_state.get_mutable_vector(self._counts_state).SetFromVector(counts)
        discrete_state.get_mutable_vector(self._last_state).SetFromVector([float(verdict)])
        if verdict not in (FrameVerdict.MISSING, FrameVerdict.OCCLUDED):
            discrete_state.get_mutable_vector(self._previous_state).SetFromVector(contour)
        visible = self._visible(context)
        if visible is not None and np.all(np.isfinite(self._out_port.Eval(context))):
            discrete_state.get_mutable_vector(self._seen_state).SetFromVector(
                visible.astype(float))
        run = self._state(context, self._outlier_run_state)[0]
        run = run + 1 if verdict == FrameVerdict.OUTLIER else 0
        discrete_state.get_mutable_vector(self._outlier_run_state).SetFromVector([run])
        if verdict == FrameVerdict.NEW:
            history = self._state(context, self._history_state)
            if self._state(context, self._outlier_run_state)[0] >= self._config.outlier_run:
                history = np.full_like(history, np.nan)  # a new level: forget the old one
            discrete_state.get_mutable_vector(self._history_state).SetFromVector(
                np.concatenate([history[1:], [ase]]))
