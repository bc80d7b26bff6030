"""Shared test helpers: headless, offline, small."""

import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem


def advance_periodic(system, context, times: int = 1) -> None:
    """Apply a system's unique periodic discrete update ``times`` times (Drake-way unit test)."""
    for _ in range(times):
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))


class LinearContourPlant(LeafSystem):
    """Toy 'object': contour c = c0 + A r, a known linear function of the planar pose.

    Input ``pose`` (3), output ``contour`` (2K). Its interaction matrix in any
    orthonormal basis U of range(A) is U^T A, so Proposition 1 can be checked exactly.
    """

    def __init__(self, c0: np.ndarray, A: np.ndarray, origin: np.ndarray | None = None):
        """``origin``: a spatial pose (7); the contour is then c0 + A d, d the world-frame
        twist from ``origin`` to the pose (A: 2K x 6)."""
        super().__init__()
        self.c0, self.A = np.asarray(c0, float), np.asarray(A, float)
        self._origin = origin
        self._pose = self.DeclareVectorInputPort("pose", 3 if origin is None else 7)
        self.DeclareVectorOutputPort("contour", self.c0.size, self._calc,
                                     {self._pose.ticket()})

    def _calc(self, context, out):
        from systems.pose_space import SPATIAL

        pose = self._pose.Eval(context)
        coordinates = pose if self._origin is None else SPATIAL.difference(self._origin, pose)
        out.SetFromVector(self.c0 + self.A @ coordinates)


@pytest.fixture
def linear_object():
    """c0 and a well-conditioned A (100 x 3) in pixels per (m, m, rad)."""
    rng = np.random.default_rng(7)
    c0 = rng.uniform(100.0, 500.0, size=100)
    A = np.linalg.qr(rng.normal(size=(100, 3)))[0] * np.array([600.0, 500.0, 80.0])
    return c0, A


def default_frame(scenario):
    """The station of ``scenario`` at rest at its initial pose (an OpenLoop, nothing
    simulated yet)."""
    from diagrams.station import OpenLoop, make_station

    return OpenLoop(make_station(scenario))


def sensed_point_errors(loop) -> np.ndarray:
    """Per-point pixel distance between the contour the sensor sees and the projection."""
    return np.linalg.norm((loop.read("contour") - loop.read("true_contour")).reshape(-1, 2),
                          axis=1)
