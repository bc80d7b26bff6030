"""Fault injection between the sensor and the servo: how a real camera fails, seeded.

``--fault KIND:ARG`` (repeatable, applied in the order given), per frame f (the
sampling instant's index from t = 0, which is the servo iteration while no frame
was held):

* ``nan:P``        the whole frame is NaN with probability P (a dropped frame);
* ``nan-points:N`` N random coordinates pairs (points) are NaN in every frame;
* ``garbage:P``    with probability P the frame is K random points in the image;
* ``repeat:P``     with probability P the previous frame is delivered again;
* ``stale:N``      every frame is N frames old (a camera with N frames of latency);
* ``nudge:PX@F``   from frame F on every point is PX pixels to the right (the camera
  was bumped: the target, recorded before, no longer matches the scene);
* ``freeze@F``     from frame F on, frame F forever;
* ``lose@F``       from frame F on, NaN (the object left the view for good);
* ``reverse``      the samples in reverse order (an extractor that walks the outline
  the other way).

The draws are a pure function of (seed, frame, the fault's place in the list), so
runs are reproducible and contexts independent.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

FAULT_KINDS = {  # kind: (takes a value, takes a frame)
    "nan": (True, False), "nan-points": (True, False), "garbage": (True, False),
    "repeat": (True, False), "stale": (True, False), "nudge": (True, True),
    "freeze": (False, True), "lose": (False, True), "reverse": (False, False),
}
#: Bounds of a fault's argument: a frame within any run (max_iterations' range), the
#: frames a stale camera may lag (its buffer is allocated: N x 2K), points of a contour,
#: a nudge within any image.
MAX_FRAME = 100_000
MAX_STALE = 300
MAX_SAMPLES = 2000
MAX_NUDGE_PX = 10_000
_SYNTAX = re.compile(r"^(?P<kind>[a-z-]+)(?::(?P<value>[^@]+))?(?:@(?P<frame>.+))?$")
FAULT_HELP = ("nan:P, nan-points:N, garbage:P, repeat:P, stale:N, nudge:PX@FRAME, "
              "freeze@FRAME, lose@FRAME, reverse")


@dataclass(frozen=True)
class Fault:
    kind: str
    value: float = 0.0
    frame: int = 0

    def __str__(self) -> str:
        takes_value, takes_frame = FAULT_KINDS[self.kind]
        value = f":{self.value:g}" if takes_value else ""
        return self.kind + value + (f"@{self.frame}" if takes_frame else "")

    @staticmethod
    def parse(text: str) -> Fault:
        """``KIND[:ARG][@FRAME]``; a ValueError naming what is wrong otherwise."""
        match = _SYNTAX.match(text.strip())
        if match is None or match["kind"] not in FAULT_KINDS:
            raise ValueError(f"--fault {text!r}: expected one of {FAULT_HELP}")
        kind = match["kind"]
        takes_value, takes_frame = FAULT_KINDS[kind]
        if takes_value != (match["value"] is not None) or takes_frame != (
                match["frame"] is not None):
            form = next(f for f in FAULT_HELP.split(", ") if f.split(":")[0].split("@")[0]
                        == kind)
            raise ValueError(f"--fault {text!r}: {kind} is written {form}")
        try:
            value = float(match["value"]) if takes_value else 0.0
            frame = int(match["frame"]) if takes_frame else 0
        except ValueError:
            raise ValueError(f"--fault {text!r}: ARG must be a number and FRAME an "
                             "integer") from None
        fault = Fault(kind, value, frame)
        problem = fault.problem()
        if problem:
            raise ValueError(f"--fault {text!r}: {problem}")
        return fault

    def problem(self) -> str | None:
        if not np.isfinite(self.value) or not 0 <= self.frame <= MAX_FRAME:
            return f"ARG must be finite and FRAME in [0, {MAX_FRAME}]"
        if self.kind in ("nan", "garbage", "repeat") and not 0 <= self.value <= 1:
            return "P must be a probability in [0, 1]"
        if self.kind == "nan-points" and not (
                1 <= self.value <= MAX_SAMPLES and self.value == int(self.value)):
            return f"N must be a whole number in [1, {MAX_SAMPLES}] (contour points)"
        if self.kind == "stale" and not (
                1 <= self.value <= MAX_STALE and self.value == int(self.value)):
            return f"N must be a whole number of frames in [1, {MAX_STALE}]"
        if self.kind == "nudge" and not abs(self.value) <= MAX_NUDGE_PX:
            return f"PX must be within +-{MAX_NUDGE_PX} px (beyond any image)"
        return None


def inject(faults, contour: np.ndarray, frame: int, past: np.ndarray, previous: np.ndarray,
           frozen: np.ndarray, seed: int, image_size, num_samples: int | None = None
           ) -> np.ndarray:
    """The frame the servo receives: ``contour`` the sensor's (2K; or 3K, an RGB-D
    contour of ``num_samples`` K: the faults act on its (u, v) and on the depths of the
    points they touch), ``past`` the sensor's previous frames (rows, newest last, NaN
    before any), ``previous`` the frame delivered last, ``frozen`` the frame delivered at
    a freeze's frame (NaN before)."""
    c = np.array(contour, dtype=float)
    K = c.size // 2 if num_samples is None else num_samples
    depths = c.size > 2 * K
    for j, fault in enumerate(faults):
        rng = np.random.default_rng([seed, frame, j])
        kind, value = fault.kind, fault.value
        if kind == "nan" and rng.random() < value:
            c[:] = np.nan
        elif kind == "nan-points":
            points = rng.choice(K, size=min(int(value), K), replace=False)
            c[2 * points] = np.nan
            c[2 * points + 1] = np.nan
            if depths:
                c[2 * K + points] = np.nan
        elif kind == "garbage" and rng.random() < value:
            c[:2 * K] = (rng.random((K, 2)) * np.asarray(image_size, dtype=float)).ravel()
        elif kind == "repeat" and rng.random() < value and np.all(np.isfinite(previous)):
            c = previous.copy()
        elif kind == "stale":
            c = past[-int(value)].copy()
        elif kind == "nudge" and frame >= fault.frame:
            c[0:2 * K:2] += value
        elif kind == "freeze" and frame > fault.frame:
            c = frozen.copy()
        elif kind == "lose" and frame >= fault.frame:
            c[:] = np.nan
        elif kind == "reverse":
            c[:2 * K] = c[:2 * K].reshape(K, 2)[::-1].ravel()
            c[2 * K:] = c[2 * K:][::-1]
    return c


class FaultInjector(LeafSystem):
    """The faults, between a sensor's ``contour`` and the servo's.

    .. pydrake_system::

        name: FaultInjector
        input_ports:
        - contour
        output_ports:
        - contour

    Direct feedthrough at each sampling instant (``inject`` of the input and the
    Context), whose periodic update at the same instant then stores the frame count,
    the sensor's recent frames, the frame delivered and a freeze's frame.
    """

    def __init__(self, faults, num_samples: int, image_size, period: float, seed: int,
                 per_sample: int = 2):
        """``per_sample``: 2 for a 2-D contour, 3 for an RGB-D one."""
        super().__init__()
        self._faults = tuple(faults)
        self._seed, self._size, self._K = seed, tuple(image_size), num_samples
        n = per_sample * num_samples
        depth = max([int(f.value) for f in self._faults if f.kind == "stale"] + [1])
        self._n, self._depth = n, depth
        self._freeze = next((f.frame for f in self._faults if f.kind == "freeze"), None)
        self._in_port = self.DeclareVectorInputPort("contour", n)
        self._frame_state = self.DeclareDiscreteState(1)
        self._past_state = self.DeclareDiscreteState(np.full(n * depth, np.nan))
        self._previous_state = self.DeclareDiscreteState(np.full(n, np.nan))
        self._frozen_state = self.DeclareDiscreteState(np.full(n, np.nan))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._advance)
        self._out_port = self.DeclareVectorOutputPort("contour", n, self._calc, {
            self._in_port.ticket(), self.all_state_ticket()})

    def get_contour_input_port(self):
        return self._in_port

    def get_contour_output_port(self):
        return self._out_port

    def _value(self, context, index) -> np.ndarray:
        return context.get_discrete_state(index).get_value()

    def _delivered(self, context) -> np.ndarray:
        return inject(self._faults, self._in_port.Eval(context),
                      int(self._value(context, self._frame_state)[0]),
                      self._value(context, self._past_state).reshape(self._depth, self._n),
                      self._value(context, self._previous_state),
                      self._value(context, self._frozen_state), self._seed, self._size,
                      self._K)

    def _calc(self, context, output: BasicVector):
        output.SetFromVector(self._delivered(context))

    def _advance(self, context, state):
        frame = int(self._value(context, self._frame_state)[0])
        delivered = self._delivered(context)
        past = self._value(context, self._past_state).reshape(self._depth, self._n)
        past = np.vstack([past[1:], np.asarray(self._in_port.Eval(context))[None, :]])
        state.get_mutable_vector(self._past_state).SetFromVector(past.ravel())
        state.get_mutable_vector(self._previous_state).SetFromVector(delivered)
        if frame == self._freeze:
            state.get_mutable_vector(self._frozen_state).SetFromVector(delivered)
        state.get_mutable_vector(self._frame_state).SetFromVector([frame + 1])
