"""Projected-contour sensor: the paper's numerical-simulation sensor (Sect. 5).

An object is described to the sensor by a *contour model*: K points, each fixed
in the frame of one body of the plant. The sensor reads the bodies' world poses,
maps the points to the world and projects them with a pinhole camera. The result
is the ordered contour ``c = [u_1, v_1, ..., u_K, v_K]`` of eq. (1), in pixels.

A rigid object has all K points on one body; a discretized cable spreads them
along its segments. This sensor is exact (no image processing): it is the fast
sensor for sweeps and the ground truth for the rendered vision pipeline.

Pure helpers here build contour models of planar outlines (closed polygons),
ordered as the paper's closed-contour pipeline orders them (Sect. 6.1): the
first sample is where the ray from the grasp point through the centroid leaves
the outline, and the samples go clockwise as seen from above the table (which is
clockwise in the image of any camera that looks at the table from above).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from systems.camera_model import PinholeCamera


@dataclass(frozen=True)
class ContourModel:
    """K contour points, point j fixed at ``p_BQ[j]`` in body ``body_indices[j]``."""

    body_indices: np.ndarray  # (K,) int: plant BodyIndex of each point
    p_BQ: np.ndarray  # (K, 3) point positions in their body frames, metres

    def __post_init__(self):
        if self.p_BQ.ndim != 2 or self.p_BQ.shape[1] != 3:
            raise ValueError(f"contour model points must be (K, 3), got {self.p_BQ.shape}")
        if len(self.body_indices) != self.p_BQ.shape[0]:
            raise ValueError("contour model needs exactly one body index per point")
        if self.p_BQ.shape[0] < 2:
            raise ValueError("a contour needs at least 2 points")

    @property
    def num_samples(self) -> int:
        return self.p_BQ.shape[0]


def polygon_area_centroid(vertices: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed area (positive if counter-clockwise) and area centroid of a polygon."""
    v = np.asarray(vertices, dtype=float)
    w = np.roll(v, -1, axis=0)
    cross = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    area = 0.5 * np.sum(cross)
    if abs(area) < 1e-12:
        raise ValueError("polygon has zero area")
    centroid = np.sum((v + w) * cross[:, None], axis=0) / (6.0 * area)
    return area, centroid


def _ray_exit_arclength(v: np.ndarray, origin: np.ndarray, direction: np.ndarray,
                        t_min: float) -> float:
    """Arc length, along the closed polygon v, of its first crossing with the ray
    origin + t * direction for t >= t_min."""
    edges = np.roll(v, -1, axis=0) - v
    edge_lengths = np.linalg.norm(edges, axis=1)
    start_arclength = np.concatenate([[0.0], np.cumsum(edge_lengths)[:-1]])
    best_t, best_s = np.inf, None
    for a, e, s0, length in zip(v, edges, start_arclength, edge_lengths, strict=True):
        # Solve origin + t d = a + u e for (t, u).
        matrix = np.column_stack([direction, -e])
        if abs(np.linalg.det(matrix)) < 1e-14:
            continue
        t, u = np.linalg.solve(matrix, a - origin)
        if t >= t_min - 1e-12 and -1e-12 <= u <= 1.0 + 1e-12 and t < best_t:
            best_t, best_s = t, s0 + np.clip(u, 0.0, 1.0) * length
    if best_s is None:
        raise ValueError(
            "the ray from the grasp point through the centroid never leaves the outline")
    return best_s


def sample_closed_outline(vertices: np.ndarray, num_samples: int,
                          grasp_point: np.ndarray) -> np.ndarray:
    """K points uniformly spaced by arc length along a closed planar polygon.

    Args:
        vertices: (V, 2) polygon vertices in the object frame (either winding).
        num_samples: K.
        grasp_point: (2,) where the robot holds the object, object frame.

    Returns:
        (K, 2) points, clockwise seen from +z, the first one where the ray from
        ``grasp_point`` through the area centroid crosses the outline beyond the
        centroid (the paper's starting-sample rule for closed contours).
    """
    if num_samples < 3:
        raise ValueError(f"a closed contour needs at least 3 samples, got {num_samples}")
    v = np.asarray(vertices, dtype=float)
    area, centroid = polygon_area_centroid(v)
    if area > 0:  # make the winding clockwise seen from +z
        v = v[::-1]
    direction = centroid - np.asarray(grasp_point, dtype=float)
    if np.linalg.norm(direction) < 1e-9:
        direction = np.array([1.0, 0.0])  # grasped at the centroid: start along +x
    direction /= np.linalg.norm(direction)
    # Ray parameter of the centroid is |centroid - grasp|; crossing must lie beyond it.
    t_centroid = float(np.dot(centroid - grasp_point, direction))
    s_start = _ray_exit_arclength(v, np.asarray(grasp_point, float), direction, t_centroid)

    closed = np.vstack([v, v[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(seg)])
    perimeter = cumulative[-1]
    s = (s_start + perimeter * np.arange(num_samples) / num_samples) % perimeter
    return np.column_stack([np.interp(s, cumulative, closed[:, 0]),
                            np.interp(s, cumulative, closed[:, 1])])


def rectangle_vertices(length: float, width: float) -> np.ndarray:
    """Vertices of a length x width rectangle centred at the origin (along x)."""
    if length <= 0 or width <= 0:
        raise ValueError(f"rectangle sides must be positive, got {length} x {width}")
    hx, hy = 0.5 * length, 0.5 * width
    return np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])


def planar_outline_model(body_index: int, outline_xy: np.ndarray, height: float) -> ContourModel:
    """Contour model of an outline drawn at height ``height`` in one body's frame."""
    outline_xy = np.asarray(outline_xy, dtype=float)
    p_BQ = np.column_stack([outline_xy, np.full(len(outline_xy), height)])
    return ContourModel(np.full(len(outline_xy), int(body_index)), p_BQ)


def project_contour(camera: PinholeCamera, model: ContourModel,
                    body_poses: list[RigidTransform]) -> np.ndarray:
    """The contour vector c (2K,) = [u_1, v_1, ..., u_K, v_K] in pixels."""
    p_WQ = np.empty_like(model.p_BQ)
    for body in np.unique(model.body_indices):
        rows = model.body_indices == body
        X_WB = body_poses[int(body)]
        p_WQ[rows] = model.p_BQ[rows] @ X_WB.rotation().matrix().T + X_WB.translation()
    return camera.project(p_WQ).reshape(-1)


class ProjectedContourSensor(LeafSystem):
    """Ordered object contour in pixels, by exact pinhole projection.

    .. pydrake_system::

        name: ProjectedContourSensor
        input_ports:
        - body_poses
        output_ports:
        - contour

    ``body_poses`` takes ``MultibodyPlant.get_body_poses_output_port()``.
    ``contour`` is the 2K vector [u_1, v_1, ..., u_K, v_K] (pixels; may lie
    outside the image bounds if the object leaves the field of view).
    """

    def __init__(self, camera: PinholeCamera, model: ContourModel):
        super().__init__()
        self._camera = camera
        self._model = model
        self._body_poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._contour_port = self.DeclareVectorOutputPort(
            "contour", 2 * model.num_samples, self._calc_contour,
            prerequisites_of_calc={self._body_poses_port.ticket()})

    @property
    def camera(self) -> PinholeCamera:
        return self._camera

    @property
    def contour_model(self) -> ContourModel:
        return self._model

    def get_body_poses_input_port(self):
        return self._body_poses_port

    def get_contour_output_port(self):
        return self._contour_port

    def _calc_contour(self, context, output):
        poses = self._body_poses_port.Eval(context)
        output.SetFromVector(project_contour(self._camera, self._model, poses))
