"""Projected-contour sensor: the paper's numerical-simulation sensor (Sect. 5).

An object is described to the sensor by a *contour model*: the points of its
outline (the corners of a plate's top face, or the vertices of a cable's centre
line), each fixed in the frame of one body of the plant, plus the grasp point.
The sensor maps them to the world with the bodies' poses, projects them with a
pinhole camera, and samples the image-space outline with exactly the functions
the vision pipeline uses (``systems.contour_sampling``): K points uniformly spaced
in the image (Algorithm 2), closed outlines ordered clockwise from the ray grasp
point -> centroid. The result is the ordered contour
``c = [u_1, v_1, ..., u_K, v_K]`` of eq. (1), in pixels.

This sensor is exact (no image processing): the fast sensor for sweeps and the
ground truth for the rendered vision pipeline.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import GeometryConfigurationVector
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from systems.camera_model import PinholeCamera
from systems.contour_sampling import closed_contour_samples, open_contour_samples
from systems.image_stage import ExtractionStatus
from systems.pose_space import PLANAR, PoseSpace, rotation_matrix


@dataclass(frozen=True)
class ContourModel:
    """Outline points (point j fixed at ``p_BQ[j]`` in body ``body_indices[j]``), in
    order along the outline, and the grasp point (for closed outlines).

    A deformable object's outline follows its mesh instead: ``deformable_id`` is the
    GeometryId of the deformable body and ``deformable_vertices`` the indices of its
    outline vertices, in order (``body_indices`` and ``p_BQ`` then hold the reference
    mesh's outline, for the checks below)."""

    body_indices: np.ndarray  # (N,) int: plant BodyIndex of each outline point
    p_BQ: np.ndarray  # (N, 3) outline points in their body frames, metres
    closed: bool
    num_samples: int  # K
    grasp_body: int = 0
    p_BG: np.ndarray = None  # (3,) grasp point in grasp_body's frame (closed outlines)
    deformable_id: object = None  # GeometryId of a deformable body's outline
    deformable_vertices: np.ndarray = None  # (N,) its outline vertices, in order
    start_rule: str = "ray"  # closed outlines: where the ordering starts (contour_sampling)

    def __post_init__(self):
        if self.p_BQ.ndim != 2 or self.p_BQ.shape[1] != 3:
            raise ValueError(f"contour model points must be (N, 3), got {self.p_BQ.shape}")
        if len(self.body_indices) != self.p_BQ.shape[0]:
            raise ValueError("contour model needs exactly one body index per point")
        if self.p_BQ.shape[0] < (3 if self.closed else 2):
            raise ValueError("an outline needs at least 3 points (closed) or 2 (open)")
        if self.num_samples < 3:
            raise ValueError(f"a contour needs at least 3 samples, got {self.num_samples}")
        if self.closed and self.p_BG is None:
            raise ValueError("a closed contour model needs its grasp point (p_BG)")


def rectangle_vertices(length: float, width: float) -> np.ndarray:
    """Vertices of a length x width rectangle centred at the origin (along x)."""
    if length <= 0 or width <= 0:
        raise ValueError(f"rectangle sides must be positive, got {length} x {width}")
    hx, hy = 0.5 * length, 0.5 * width
    return np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])


def planar_outline_model(body_index: int, outline_xy: np.ndarray, height: float,
                         grasp_xy: np.ndarray, num_samples: int) -> ContourModel:
    """Closed contour model of a polygon drawn at ``height`` in one body's frame."""
    outline_xy = np.asarray(outline_xy, dtype=float)
    p_BQ = np.column_stack([outline_xy, np.full(len(outline_xy), height)])
    grasp = np.array([grasp_xy[0], grasp_xy[1], height])
    return ContourModel(np.full(len(outline_xy), int(body_index)), p_BQ, True, num_samples,
                        int(body_index), grasp)


def _to_world(body_indices, p_BQ, body_poses) -> np.ndarray:
    p_WQ = np.empty_like(p_BQ)
    for body in np.unique(body_indices):
        rows = body_indices == body
        X_WB = body_poses[int(body)]
        p_WQ[rows] = p_BQ[rows] @ X_WB.rotation().matrix().T + X_WB.translation()
    return p_WQ


def outline_points(model: ContourModel, body_poses: list[RigidTransform],
                   vertex_positions: np.ndarray | None = None) -> np.ndarray:
    """World points (N, 3) of the outline: rigid points through their bodies' poses, or
    the deformable outline's vertices (``vertex_positions``, 3 x V or 3V)."""
    if model.deformable_id is None:
        return _to_world(model.body_indices, model.p_BQ, body_poses)
    return np.asarray(vertex_positions).reshape(-1, 3)[model.deformable_vertices]


def project_contour(camera: PinholeCamera, model: ContourModel,
                    body_poses: list[RigidTransform],
                    vertex_positions: np.ndarray | None = None) -> np.ndarray:
    """The contour vector c (2K,) = [u_1, v_1, ..., u_K, v_K] in pixels."""
    outline = camera.project(outline_points(model, body_poses, vertex_positions))
    if not model.closed:
        return open_contour_samples(outline, model.num_samples)
    grasp = camera.project(body_poses[model.grasp_body].multiply(model.p_BG))[0]
    return closed_contour_samples(outline, grasp, model.num_samples, model.start_rule)


def project_grasp_point(camera: PinholeCamera, model: ContourModel,
                        body_poses: list[RigidTransform]) -> np.ndarray:
    """Pixel of the grasp point (the ideal end-effector tracker)."""
    return camera.project(body_poses[model.grasp_body].multiply(model.p_BG))[0]


class ProjectedContourSensor(LeafSystem):
    """Ordered object contour in pixels, by exact pinhole projection.

    .. pydrake_system::

        name: ProjectedContourSensor
        input_ports:
        - body_poses
        - deformable_configuration (deformable outlines only)
        output_ports:
        - contour
        - status
        - visible_contour
        - grasp_point
        - end_points

    ``body_poses`` takes ``MultibodyPlant.get_body_poses_output_port()``; a deformable
    outline also needs ``deformable_configuration``
    (``MultibodyPlant.get_deformable_body_configuration_output_port()``).
    ``contour`` is the 2K vector [u_1, v_1, ..., u_K, v_K] (pixels; may lie
    outside the image bounds if the object leaves the field of view). ``status``
    is an ``ExtractionStatus`` code: OK when every sample lies in the image,
    CONTOUR_REJECTED when one does not (the contour is output all the same: this
    sensor is the ground truth). ``visible_contour`` is what a camera delivers: the
    contour with each sample outside the image NaN (a partial view: the servo holds, or
    with ``servo.occlusion: complete`` completes it, ``systems.occlusion``).
    ``grasp_point`` is the grasp point's pixel (closed outlines; the ideal marker
    tracker the vision pipeline uses to order its contour). ``end_points`` are the
    pixels of the outline's first and last points [u0, v0, u1, v1] (for a cable: the
    clamped tip and the gripper, the two known ends the open-contour pipeline uses).
    """

    def __init__(self, camera: PinholeCamera, model: ContourModel):
        super().__init__()
        self._camera = camera
        self._model = model
        self._body_poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        outline_tickets = {self._body_poses_port.ticket()}
        self._deformable_port = None
        if model.deformable_id is not None:
            self._deformable_port = self.DeclareAbstractInputPort(
                "deformable_configuration", AbstractValue.Make(GeometryConfigurationVector()))
            outline_tickets.add(self._deformable_port.ticket())
        self._contour_port = self.DeclareVectorOutputPort(
            "contour", 2 * model.num_samples, self._calc_contour,
            prerequisites_of_calc=outline_tickets)
        self._status_port = self.DeclareVectorOutputPort(
            "status", 1, self._calc_status, prerequisites_of_calc=outline_tickets)
        self._visible_port = self.DeclareVectorOutputPort(
            "visible_contour", 2 * model.num_samples, self._calc_visible,
            prerequisites_of_calc=outline_tickets)
        self._grasp_port = self.DeclareVectorOutputPort(
            "grasp_point", 2, self._calc_grasp,
            prerequisites_of_calc={self._body_poses_port.ticket()})
        self._ends_port = self.DeclareVectorOutputPort(
            "end_points", 4, self._calc_ends, prerequisites_of_calc=outline_tickets)

    @property
    def camera(self) -> PinholeCamera:
        return self._camera

    @property
    def contour_model(self) -> ContourModel:
        return self._model

    def get_body_poses_input_port(self):
        return self._body_poses_port

    def get_deformable_configuration_input_port(self):
        return self._deformable_port

    def get_contour_output_port(self):
        return self._contour_port

    def get_status_output_port(self):
        return self._status_port

    def get_visible_contour_output_port(self):
        return self._visible_port

    def get_grasp_point_output_port(self):
        return self._grasp_port

    def get_end_points_output_port(self):
        return self._ends_port

    def _vertex_positions(self, context) -> np.ndarray | None:
        if self._deformable_port is None:
            return None
        return self._deformable_port.Eval(context).value(self._model.deformable_id)

    def _calc_contour(self, context, output):
        poses = self._body_poses_port.Eval(context)
        output.SetFromVector(project_contour(self._camera, self._model, poses,
                                             self._vertex_positions(context)))

    def _inside(self, context) -> np.ndarray:
        uv = np.asarray(self._contour_port.Eval(context)).reshape(-1, 2)
        return np.all((uv >= -0.5) & (uv <= [self._camera.width - 0.5,
                                             self._camera.height - 0.5]), axis=1)

    def _calc_status(self, context, output):
        output.SetFromVector([float(ExtractionStatus.OK if self._inside(context).all()
                                    else ExtractionStatus.CONTOUR_REJECTED)])

    def _calc_visible(self, context, output):
        uv = np.asarray(self._contour_port.Eval(context)).reshape(-1, 2)
        output.SetFromVector(np.where(self._inside(context)[:, None], uv, np.nan).ravel())

    def _calc_grasp(self, context, output):
        if not self._model.closed:
            output.SetFromVector(np.full(2, np.nan))
            return
        poses = self._body_poses_port.Eval(context)
        output.SetFromVector(project_grasp_point(self._camera, self._model, poses))

    def _calc_ends(self, context, output):
        points = outline_points(self._model, self._body_poses_port.Eval(context),
                                self._vertex_positions(context))
        output.SetFromVector(self._camera.project(points[[0, -1]]).ravel())


class KinematicPixels(LeafSystem):
    """The ideal tracker from the measured gripper pose and the calibrated camera (a
    real arm: no simulated bodies to project): the grasp point's pixel and the known
    ends of an open contour (a fixed clamp point, then the gripper).

    .. pydrake_system::

        name: KinematicPixels
        input_ports:
        - gripper_pose
        output_ports:
        - grasp_point
        - end_points

    The grasp point is the gripper's (x, y) at ``height`` (the object's contour plane)
    for a planar pose; for a spatial one (``space``: position and unit quaternion) the
    point ``height`` along the gripper's z from its origin (the contour plane's offset).
    ``clamp_point`` the world point of the clamped end (None: a closed contour, and the
    first end is NaN).
    """

    def __init__(self, camera: PinholeCamera, height: float, clamp_point,
                 space: PoseSpace = PLANAR):
        super().__init__()
        self._camera, self._height, self._space = camera, float(height), space
        self._clamp = None if clamp_point is None else np.asarray(clamp_point, dtype=float)
        self._pose_port = self.DeclareVectorInputPort("gripper_pose", space.size)
        self._grasp_port = self.DeclareVectorOutputPort(
            "grasp_point", 2, lambda context, output: output.SetFromVector(
                self._gripper_pixel(context)), {self._pose_port.ticket()})
        self._ends_port = self.DeclareVectorOutputPort(
            "end_points", 4, self._calc_ends, {self._pose_port.ticket()})

    def get_gripper_pose_input_port(self):
        return self._pose_port

    def get_grasp_point_output_port(self):
        return self._grasp_port

    def get_end_points_output_port(self):
        return self._ends_port

    def _gripper_pixel(self, context) -> np.ndarray:
        pose = self._pose_port.Eval(context)
        if self._space.spatial:
            point = pose[:3] + rotation_matrix(pose[3:])[:, 2] * self._height
        else:
            point = np.array([pose[0], pose[1], self._height])
        return self._camera.project(point[None, :])[0]

    def _calc_ends(self, context, output):
        clamp = np.full(2, np.nan) if self._clamp is None else \
            self._camera.project(self._clamp[None, :])[0]
        output.SetFromVector(np.concatenate([clamp, self._gripper_pixel(context)]))
