"""The object's points in the world, from the simulator's ground truth: the true shape.

The ASE compares contours in the image, and an average can be met in a wrong shape
(a cable whose held tip curls the other way). A simulated plant knows where the
object is: its *shape points* (a plate's corners, a cable's nodes, the sponge's
top-face vertices) in the world, and ``shape_error`` the 3-D distance between the
points at the end of a run and at the target, point by point (max and RMS). A real
arm has no such port: its shape error is unknown (None), never made up.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import GeometryConfigurationVector
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from systems.contour_sensor import outline_points


@dataclass(frozen=True)
class ShapePoints:
    """Points of an object, each fixed at ``p_BQ[j]`` in body ``body_indices[j]``, or a
    deformable body's vertices (``deformable_id``, ``deformable_vertices``): the same
    description as a ``ContourModel``'s outline (``outline_points`` reads either)."""

    body_indices: np.ndarray  # (N,) int
    p_BQ: np.ndarray  # (N, 3) metres
    deformable_id: object = None
    deformable_vertices: np.ndarray = None  # (N,) vertex indices

    def __post_init__(self):
        if self.p_BQ.ndim != 2 or self.p_BQ.shape[1] != 3 or not len(self.p_BQ):
            raise ValueError(f"shape points must be (N, 3), N > 0; got {self.p_BQ.shape}")
        if len(self.body_indices) != len(self.p_BQ):
            raise ValueError("shape points need exactly one body index per point")
        if self.deformable_id is not None and (
                self.deformable_vertices is None or
                len(self.deformable_vertices) != len(self.p_BQ)):
            raise ValueError("a deformable body's shape points need one vertex per point")

    @staticmethod
    def of_outline(model) -> "ShapePoints":
        """The outline points of a ``ContourModel`` (a plate's corners, a cable's nodes)."""
        return ShapePoints(model.body_indices, model.p_BQ, model.deformable_id,
                           model.deformable_vertices)

    @property
    def size(self) -> int:
        return len(self.p_BQ)


def shape_error(points, target_points) -> dict | None:
    """Point-by-point 3-D distances (mm) between an object's points and the same points
    at the target: ``{"max": ..., "rms": ...}``; None when either is unknown (absent, or
    not finite) or they do not pair up."""
    if points is None or target_points is None:
        return None
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    target_points = np.asarray(target_points, dtype=float).reshape(-1, 3)
    if points.shape != target_points.shape or not (
            np.all(np.isfinite(points)) and np.all(np.isfinite(target_points))):
        return None
    distances = 1e3 * np.linalg.norm(points - target_points, axis=1)
    return {"max": float(distances.max()), "rms": float(np.sqrt(np.mean(distances ** 2)))}


class ObjectPoints(LeafSystem):
    """The world positions of an object's shape points (the simulator's ground truth).

    .. pydrake_system::

        name: ObjectPoints
        input_ports:
        - body_poses (rigid bodies' points)
        - deformable_configuration (a deformable body's vertices)
        output_ports:
        - object_points

    ``body_poses`` (None for a deformable body's points) takes
    ``MultibodyPlant.get_body_poses_output_port()``, ``deformable_configuration`` (None for
    rigid bodies' points) the plant's
    ``get_deformable_body_configuration_output_port()``. ``object_points`` is the 3N
    vector [x_1, y_1, z_1, ...] (m, world frame), in the order of ``points``.
    """

    def __init__(self, points: ShapePoints):
        super().__init__()
        self._points = points
        self._body_poses_port = self._deformable_port = None
        if points.deformable_id is None:
            self._body_poses_port = self.DeclareAbstractInputPort(
                "body_poses", AbstractValue.Make([RigidTransform()]))
            tickets = {self._body_poses_port.ticket()}
        else:
            self._deformable_port = self.DeclareAbstractInputPort(
                "deformable_configuration", AbstractValue.Make(GeometryConfigurationVector()))
            tickets = {self._deformable_port.ticket()}
        self._points_port = self.DeclareVectorOutputPort(
            "object_points", 3 * points.size, self._calc_points, prerequisites_of_calc=tickets)

    def get_body_poses_input_port(self):
        return self._body_poses_port

    def get_deformable_configuration_input_port(self):
        return self._deformable_port

    def get_object_points_output_port(self):
        return self._points_port

    def _calc_points(self, context, output):
        if self._deformable_port is None:
            poses, vertices = self._body_poses_port.Eval(context), None
        else:
            poses = None
            vertices = self._deformable_port.Eval(context).value(self._points.deformable_id)
        output.SetFromVector(outline_points(self._points, poses, vertices).ravel())
