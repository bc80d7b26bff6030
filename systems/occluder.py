"""An occluder that crosses the camera's view, and the samples it hides (issue 27).

The occluder is a box (a bar, a tool passing by) that moves in a straight line from
``start`` to ``end`` over ``duration`` seconds from ``start_time``, then stays: a
kinematic body of SceneGraph (the rendered camera and Meshcat see it), not of the plant
(nothing touches it). ``OccludedContour`` gives the projected sensor's view of it: a
contour sample is hidden when the camera's ray through it enters the box before it
reaches the object (``hidden_by_box``), and it is then NaN (``systems.occlusion``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import FramePoseVector
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from systems._framework import object_cache_producer
from systems.camera_model import PinholeCamera
from systems.contour_depth import curve_depths


@dataclass(frozen=True)
class OccluderPath:
    """A box of ``size`` (m, world-aligned) whose centre moves from ``start`` to ``end``
    (world, m) during [start_time, start_time + duration] (s), then stays at ``end``."""

    size: tuple[float, float, float]
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    start_time: float
    duration: float

    def __post_init__(self):
        values = [*self.size, *self.start, *self.end, self.start_time, self.duration]
        if len(self.size) != 3 or len(self.start) != 3 or len(self.end) != 3 or \
                not np.all(np.isfinite(values)):
            raise ValueError("an occluder needs a finite size, start and end (3 each) and "
                             "finite times")
        if min(self.size) <= 0 or self.start_time < 0 or self.duration <= 0:
            raise ValueError(f"an occluder needs a positive size, start_time >= 0 and "
                             f"duration > 0; got size {list(self.size)}, start_time "
                             f"{self.start_time}, duration {self.duration}")

    @property
    def half_extents(self) -> np.ndarray:
        return 0.5 * np.asarray(self.size, dtype=float)

    def position(self, time: float) -> np.ndarray:
        fraction = np.clip((time - self.start_time) / self.duration, 0.0, 1.0)
        start, end = np.asarray(self.start, dtype=float), np.asarray(self.end, dtype=float)
        return start + fraction * (end - start)


def ray_box_entry(origin: np.ndarray, directions: np.ndarray, center: np.ndarray,
                  half_extents: np.ndarray) -> np.ndarray:
    """Where each ray ``origin + t d`` (d: rows of ``directions``) enters the world-aligned
    box (its parameter t >= 0; 0 from inside); inf for a ray that misses it (the slab
    method)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        low = (center - half_extents - origin) / directions
        high = (center + half_extents - origin) / directions
    # A ray parallel to a slab: always inside it (the whole line) or never (no t).
    inside = np.abs(origin - center) <= half_extents
    parallel = directions == 0
    low = np.where(parallel, np.where(inside, -np.inf, np.inf), low)
    high = np.where(parallel, np.inf, high)
    near = np.max(np.minimum(low, high), axis=1)
    far = np.min(np.maximum(low, high), axis=1)
    hit = (near <= far) & (far >= 0)
    return np.where(hit, np.maximum(near, 0.0), np.inf)


def hidden_by_box(camera: PinholeCamera, uv: np.ndarray, depths: np.ndarray,
                  center: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
    """Which samples (pixels ``uv``, K x 2, at ``depths`` along the camera's axis, m) a
    world-aligned box hides: the ray through the pixel enters it before the sample."""
    rays_C = np.column_stack([(uv[:, 0] - camera.cx) / camera.fx,
                              (uv[:, 1] - camera.cy) / camera.fy, np.ones(len(uv))])
    rays_W = rays_C @ camera.X_WC.rotation().matrix().T  # t = depth along the axis
    entry = ray_box_entry(camera.X_WC.translation(), rays_W, np.asarray(center, float),
                          np.asarray(half_extents, float))
    return entry < depths


class Occluder(LeafSystem):
    """The occluder's pose over time.

    .. pydrake_system::

        name: Occluder
        output_ports:
        - pose
        - geometry_pose (with a SceneGraph frame)

    ``pose`` (a ``RigidTransform``) at the context's time; ``geometry_pose`` the same for
    SceneGraph (``FramePoseVector`` of ``frame_id``, when given) for its source port.
    """

    def __init__(self, path: OccluderPath, frame_id=None):
        super().__init__()
        self._path, self._frame_id = path, frame_id
        self._pose_port = self.DeclareAbstractOutputPort(
            "pose", lambda: AbstractValue.Make(RigidTransform()),
            lambda context, value: value.set_value(self.pose(context.get_time())),
            {self.time_ticket()})
        self._geometry_port = None
        if frame_id is not None:
            self._geometry_port = self.DeclareAbstractOutputPort(
                "geometry_pose", lambda: AbstractValue.Make(FramePoseVector()),
                self._calc_geometry, {self.time_ticket()})

    @property
    def path(self) -> OccluderPath:
        return self._path

    def pose(self, time: float) -> RigidTransform:
        return RigidTransform(self._path.position(time))

    def get_pose_output_port(self):
        return self._pose_port

    def get_geometry_pose_output_port(self):
        return self._geometry_port

    def _calc_geometry(self, context, value):
        poses = FramePoseVector()
        poses.set_value(self._frame_id, self.pose(context.get_time()))
        value.set_value(poses)


class OccludedContour(LeafSystem):
    """The projected sensor's contour with the samples the occluder hides NaN.

    .. pydrake_system::

        name: OccludedContour
        input_ports:
        - contour
        - outline_points
        - occluder_pose
        output_ports:
        - contour
        - hidden_fraction

    ``contour``: the 2-D contour (2K; NaN samples stay NaN); ``outline_points``: the
    object's outline in the world (3N, ``systems.object_points.ObjectPoints``), whose
    depth at each sample (``curve_depths``) the occluder must be in front of;
    ``occluder_pose``: the ``Occluder``'s. ``hidden_fraction``: the share of the K samples
    the occluder hides.
    """

    def __init__(self, camera: PinholeCamera, num_samples: int, num_points: int,
                 closed: bool, half_extents: np.ndarray):
        super().__init__()
        self._camera, self._closed = camera, bool(closed)
        self._half = np.asarray(half_extents, dtype=float)
        self._contour_port = self.DeclareVectorInputPort("contour", 2 * num_samples)
        self._points_port = self.DeclareVectorInputPort("outline_points", 3 * num_points)
        self._pose_port = self.DeclareAbstractInputPort(
            "occluder_pose", AbstractValue.Make(RigidTransform()))
        inputs = {self._contour_port.ticket(), self._points_port.ticket(),
                  self._pose_port.ticket()}
        self._hidden_cache = self.DeclareCacheEntry(
            "hidden samples", object_cache_producer(self._calc_hidden), inputs)
        tickets = inputs | {self._hidden_cache.ticket()}
        self._out_port = self.DeclareVectorOutputPort("contour", 2 * num_samples,
                                                      self._calc_contour, tickets)
        self._fraction_port = self.DeclareVectorOutputPort(
            "hidden_fraction", 1, lambda context, output: output.SetFromVector(
                [float(np.mean(self._hidden_cache.Eval(context)))]), tickets)

    def get_contour_input_port(self):
        return self._contour_port

    def get_outline_points_input_port(self):
        return self._points_port

    def get_occluder_pose_input_port(self):
        return self._pose_port

    def get_contour_output_port(self):
        return self._out_port

    def get_hidden_fraction_output_port(self):
        return self._fraction_port

    def _calc_hidden(self, context, value):
        uv = np.asarray(self._contour_port.Eval(context), dtype=float).reshape(-1, 2)
        points = np.asarray(self._points_port.Eval(context), dtype=float).reshape(-1, 3)
        hidden = np.zeros(len(uv), dtype=bool)
        seen = np.all(np.isfinite(uv), axis=1)
        depths = curve_depths(self._camera, uv[seen], points, self._closed) \
            if seen.any() and np.all(np.isfinite(points)) else None
        if depths is not None:
            hidden[seen] = hidden_by_box(self._camera, uv[seen], depths,
                                         self._pose_port.Eval(context).translation(),
                                         self._half)
        value.set_value(hidden)

    def _calc_contour(self, context, output):
        contour = np.asarray(self._contour_port.Eval(context), dtype=float).reshape(-1, 2)
        contour = np.where(self._hidden_cache.Eval(context)[:, None], np.nan, contour)
        output.SetFromVector(contour.ravel())
