"""Held objects: the scenario kinds ``!Box`` and ``!LPlate`` (flat rigid plates), and
what every object kind gives the station (``HeldObject``).

Plates lie in the table plane, welded to the gripper frame so that the grasp point
sits at the gripper's origin (grasping itself is out of scope, as in the paper). The
object frame O is at the centre of the outline's bounding box, z up, mid-thickness.

A grasp point outside the outline means the plate is held by a handle (drawn in
the tool's colour, not part of the contour): an arm holding the plate inside its
outline hides the grasped end from a camera above.
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from pydrake.geometry import Box as BoxShape
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, RigidBody, SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from systems.appearance import OBJECT_RGBA, TOOL_RGBA
from systems.contour_sensor import ContourModel, planar_outline_model, rectangle_vertices
from systems.object_points import ShapePoints
from systems.ranges import Range, range_problems

OBJECT_CLEARANCE = 0.002  # m between the table top and the object's underside


@dataclass
class HeldObject:
    """An object kind in a plant: its contour model for the sensors, and the hooks the
    station calls (``connect`` after Finalize, ``initialize`` on a new context,
    ``visualize`` with Meshcat) and its shape points (the true shape error's: the
    contour model's outline points unless given, e.g. the sponge's whole top face)."""

    body: RigidBody | None  # None for a cable (many bodies)
    contour_model: ContourModel
    connect: Callable[[DiagramBuilder, MultibodyPlant], None] = lambda builder, plant: None
    initialize: Callable[[MultibodyPlant, object], None] = lambda plant, context: None
    # What Meshcat's plant visualizer does not draw: (builder, plant, meshcat, period).
    visualize: Callable = lambda builder, plant, meshcat, period: None
    shape_points: ShapePoints | None = None

    def points(self) -> ShapePoints:
        """The points whose 3-D positions define the object's shape."""
        return self.shape_points or ShapePoints.of_outline(self.contour_model)


class LyingFlat:
    """What objects lying flat on the table share (plates, the sponge): held in the
    table plane at mid-thickness, seen by the outline of their top face, starting where
    the scenario puts the gripper. Needs ``length``, ``thickness``, ``grasp_point``,
    ``clearance`` and ``boxes``."""

    closed_contour: ClassVar[bool] = True
    clearance: ClassVar[float] = OBJECT_CLEARANCE  # m between the table and the underside
    own_initial_pose: ClassVar[bool] = False  # it starts where the scenario's pose puts it
    held_part: ClassVar[str] = "the plate"
    spatial_only: ClassVar[bool] = False

    @property
    def characteristic_length(self) -> float:
        """The length that scales the initial random motions."""
        return float(self.length)

    def rest_height(self) -> float:
        """Height of the object frame (and the gripper plane) above the table."""
        return self.clearance + 0.5 * self.thickness

    def contour_height(self) -> float:
        """Height of the plane the contour lies in: the top face."""
        return self.rest_height() + 0.5 * self.thickness

    def initial_gripper_pose(self, given) -> np.ndarray:
        return np.asarray(given, dtype=float)

    def reach(self) -> tuple:
        """No reach limit beyond the workspace box (a cable has one: ``Cable.reach``)."""
        return ()

    def lowest_height(self, X_WG: RigidTransform) -> float:
        """The lowest z (m) of the object as it rests (its ``boxes``, ``thickness`` thick:
        a plate with its handle; a sponge undeformed), held by a gripper at X_WG (the
        table top is z = 0)."""
        grasp = np.asarray(self.grasp_point, dtype=float)
        signs = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5)
                          for sz in (-0.5, 0.5)])
        corners = np.vstack([np.column_stack([centre[0] - grasp[0] + signs[:, 0] * size[0],
                                              centre[1] - grasp[1] + signs[:, 1] * size[1],
                                              signs[:, 2] * self.thickness])
                             for centre, size in self.boxes()])
        return float(np.min(X_WG.multiply(corners.T)[2]))

    def contour_plane(self, X_WG: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
        """A point and the normal (world frame) of the plane the contour lies in (the top
        face; a sponge's as it rests), held by a gripper at X_WG."""
        grasp = np.asarray(self.grasp_point, dtype=float)
        point = X_WG.multiply(np.array([-grasp[0], -grasp[1], 0.5 * self.thickness]))
        return point, X_WG.rotation().matrix()[:, 2]


@dataclass
class _Plate(LyingFlat):
    """What the flat plates share (not a scenario kind by itself)."""

    length: float = 0.30  # along the object's x axis, m
    width: float = 0.10  # along its y axis, m
    thickness: float = 0.005  # m (thin: a tilted camera sees little of the sides)
    mass: float = 0.5  # kg
    grasp_point: list[float] = field(default_factory=lambda: [-0.12, 0.0])  # object frame, m
    handle_width: float = 0.02  # m, when the grasp point is off the plate

    RANGES: ClassVar[dict[str, Range]] = {
        "length": Range(0, 2, "m, a plate the table holds", open_low=True),
        "width": Range(0, 2, "m", open_low=True),
        "thickness": Range(0, 0.5, "m", open_low=True),
        "mass": Range(0, 100, "kg, what the robots' gains carry", open_low=True),
        "grasp_point": Range(-2, 2, "m in the object frame"),
        "handle_width": Range(0, 0.5, "m", open_low=True),
    }

    def pieces(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The plate as axis-aligned rectangles: (centre xy, size xy) each."""
        raise NotImplementedError

    def outline_vertices(self) -> np.ndarray:
        """Outline polygon of the plate in the object frame."""
        raise NotImplementedError

    def _end_top(self, grasp_x: float) -> float:
        """The largest y of the plate's end on the side of ``grasp_x``."""
        return 0.5 * self.width

    def handle(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The handle from the grasp point to the plate, as (centre xy, size xy), or
        None when the grasp point lies on the plate. A handle leaves one end of the
        plate along x: the grasp point must lie beyond that end, within the width."""
        grasp = np.asarray(self.grasp_point, dtype=float)
        hx, hy, half = 0.5 * self.length, 0.5 * self.width, 0.5 * self.handle_width
        if abs(grasp[0]) <= hx and abs(grasp[1]) <= hy:
            return None
        if not (abs(grasp[0]) > hx and -hy + half <= grasp[1] <= self._end_top(grasp[0]) - half):
            raise ValueError(
                f"grasp point {grasp.tolist()} is off the plate but not beyond one of its "
                f"ends: a handle leaves the plate along x (|x| > {hx:.3f} m, y within that "
                f"end, {self.handle_width} m wide)")
        end = np.copysign(hx, grasp[0])
        return (np.array([0.5 * (grasp[0] + end), grasp[1]]),
                np.array([abs(grasp[0] - end), self.handle_width]))

    def problems(self) -> list[str]:
        if len(self.grasp_point) != 2:
            return ["object grasp_point needs 2 values (x, y in the object frame)"]
        problems = range_problems(self, "object.")
        if problems:
            return problems
        try:
            self.handle()
        except ValueError as error:
            return [str(error)]
        return []

    def boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The plate and its handle as axis-aligned rectangles: (centre xy, size xy) each."""
        handle = self.handle()
        return self.pieces() + ([] if handle is None else [handle])

    def payload(self) -> tuple[float, float]:
        """Mass (kg) and moment of inertia about the table normal through the grasp
        (kg m^2), for robots that tune their gains to what they carry."""
        grasp = np.asarray(self.grasp_point, dtype=float)
        M_Og = self.spatial_inertia().Shift([grasp[0], grasp[1], 0.0])
        return float(self.mass), float(M_Og.CalcRotationalInertia().CopyToFullMatrix3()[2, 2])

    def spatial_inertia(self) -> SpatialInertia:
        """Spatial inertia about the object frame's origin (uniform plate)."""
        pieces = self.pieces()
        areas = np.array([size.prod() for _, size in pieces])
        total = SpatialInertia.Zero()
        for (centre, size), area in zip(pieces, areas, strict=True):
            piece = SpatialInertia.SolidBoxWithMass(self.mass * area / areas.sum(), size[0],
                                                    size[1], self.thickness)
            total += piece.Shift([-centre[0], -centre[1], 0.0])
        return total

    def add_to(self, plant: MultibodyPlant, gripper: Frame, num_samples: int,
               initial_pose) -> HeldObject:
        """Weld the plate to ``gripper`` so that ``grasp_point`` is at the gripper origin
        (wherever the robot starts: ``initial_pose`` is not needed).

        The contour model is the outline of the plate's top face (its corners) and the
        grasp point; sensors sample it with ``num_samples`` points.
        """
        instance = plant.AddModelInstance("object")
        body = plant.AddRigidBody("object", instance, self.spatial_inertia())
        for j, (centre, size) in enumerate(self.pieces()):
            plant.RegisterVisualGeometry(body, RigidTransform([centre[0], centre[1], 0.0]),
                                         BoxShape(size[0], size[1], self.thickness),
                                         f"object_visual_{j}", OBJECT_RGBA)
        handle = self.handle()
        if handle is not None:
            (cx, cy), (sx, sy) = handle
            plant.RegisterVisualGeometry(body, RigidTransform([cx, cy, 0.0]),
                                         BoxShape(sx, sy, self.thickness),
                                         "object_handle_visual", TOOL_RGBA)
        del initial_pose
        grasp = np.asarray(self.grasp_point, dtype=float)
        plant.WeldFrames(gripper, body.body_frame(), RigidTransform([-grasp[0], -grasp[1], 0.0]))
        return HeldObject(body, planar_outline_model(
            int(body.index()), self.outline_vertices(), 0.5 * self.thickness, grasp,
            num_samples))


@dataclass
class Box(_Plate):
    """Scenario kind ``object: !Box {...}``: a length x width rectangular plate."""

    kind: ClassVar[str] = "box"

    def pieces(self):
        return [(np.zeros(2), np.array([self.length, self.width]))]

    def outline_vertices(self):
        return rectangle_vertices(self.length, self.width)


@dataclass
class LPlate(_Plate):
    """Scenario kind ``object: !LPlate {...}``: the length x width bounding box with a
    rectangular notch, leaving two legs ``leg_width`` wide (a non-symmetric outline)."""

    kind: ClassVar[str] = "l_shape"
    leg_width: float = 0.05  # m

    def pieces(self):
        L, W, t = self.length, self.width, self.leg_width
        return [(np.array([0.0, -0.5 * W + 0.5 * t]), np.array([L, t])),
                (np.array([-0.5 * L + 0.5 * t, 0.5 * t]), np.array([t, W - t]))]

    def outline_vertices(self):
        hx, hy, t = 0.5 * self.length, 0.5 * self.width, self.leg_width
        return np.array([[-hx, -hy], [hx, -hy], [hx, -hy + t], [-hx + t, -hy + t],
                         [-hx + t, hy], [-hx, hy]])

    def _end_top(self, grasp_x: float) -> float:
        # The +x end of an L is only its leg.
        return -0.5 * self.width + self.leg_width if grasp_x > 0 else 0.5 * self.width

    def problems(self) -> list[str]:
        if not 0 < self.leg_width < min(self.length, self.width):
            return ["LPlate leg_width must be > 0 and smaller than length and width"]
        return super().problems()
