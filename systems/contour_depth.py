"""RGB-D contours: the 2-D contour (u, v per sample) and the depth at each sample.

An RGB-D contour is c = (u_1, v_1, ..., u_K, v_K, w d_1, ..., w d_K): the 2-D contour
first (so its first 2K entries are what every 2-D consumer reads: the ASE, the frame
gate's judgement, the displays), then each sample's depth d_j along the camera's optical
axis (metres, what a depth camera measures) times a weight w in pixels per metre (the
scenario's ``servo.depth_weight``). The servo stays uncalibrated: no intrinsics, only one
more number per sample.

Two sources of depth:

* ``PlaneContourDepth``: exact, for the projected sensor. The outline of a plate lies in
  one plane of one body; each sample's ray meets that plane at its depth.
* ``CurveContourDepth``: exact, for the projected sensor's other outlines (a cable's centre
  line in space, a sponge's deformed top face): each sample's ray meets the polyline of
  the outline's world points.
* ``ImageContourDepth``: from a depth image (Drake's ``RgbdSensor``, ``ImageDepth32F``),
  read one of two ways (``DEPTH_READINGS``). ``nearest``: the nearest valid depth in a
  small window around each sample's pixel (a sample lies on the silhouette's edge, where
  half the pixels are the background behind the object: the nearest depth is the
  object's, but also the nearest of the surface's within the window, millimetres in front
  of the edge on a tilted face). ``inward`` (issue 27): the object's own depths, read
  along the contour's inward normal 3 to 6 px inside a closed outline (past the pixels
  the edge crosses) and extrapolated to the sample (inverse depth is linear along a line
  in the image for a planar surface), or across a cable's centre line at the sample; a
  sample whose depths are not of one smooth surface there (an occluder's edge, a hole) is
  invalid. A sample with no valid depth (holes, out of range) is repaired from its
  neighbours along the contour; a frame with more than ``max_invalid_fraction`` of its
  samples invalid is rejected (NaN: the servo holds, as for any missing contour), never
  NaN in a contour the servo uses.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageDepth32F

from systems._framework import object_cache_producer
from systems.camera_model import PinholeCamera
from systems.subpixel import chord_normals, outward_normals

#: px around a sample in which its depth is looked for (a 5 x 5 window).
DEPTH_WINDOW_RADIUS = 2
#: How an image's depth is read at the contour (see the module).
DEPTH_READINGS = ("nearest", "inward")
#: ``inward``: px inside a closed outline at which the object's depths are read, and how
#: far (relative, in inverse depth) they may lie off their line for one smooth surface.
INWARD_STEPS, INWARD_TOLERANCE = (3.0, 4.0, 5.0, 6.0), 0.003
#: ``inward`` on a centre line: px across it (along its normal) at which depths are read.
ACROSS_STEPS = (-1.0, 0.0, 1.0)
#: The most samples of a frame whose depth may be repaired from their neighbours.
MAX_INVALID_FRACTION = 0.25


def rgbd_contour(contour: np.ndarray, depths: np.ndarray | None, weight: float) -> np.ndarray:
    """(u, v per sample, then weight x depth per sample); all NaN when the depths are
    missing (None); a sample whose (u, v) or depth is not finite is NaN in all three (a
    sample the sensor could not see: ``systems.occlusion``)."""
    contour = np.asarray(contour, dtype=float)
    num_samples = contour.size // 2
    if depths is None:
        return np.full(3 * num_samples, np.nan)
    uv = contour.reshape(num_samples, 2)
    depths = weight * np.asarray(depths, dtype=float)
    seen = np.all(np.isfinite(uv), axis=1) & np.isfinite(depths)
    return np.concatenate([np.where(seen[:, None], uv, np.nan).ravel(),
                           np.where(seen, depths, np.nan)])


def seen_depths(contour: np.ndarray, depths_of) -> np.ndarray | None:
    """Depths (K) of a contour's finite samples by ``depths_of(uv)`` (None: a miss, then
    None), NaN at the others; None when no sample is finite."""
    uv = np.asarray(contour, dtype=float).reshape(-1, 2)
    seen = np.all(np.isfinite(uv), axis=1)
    if not seen.any():
        return None
    found = depths_of(uv[seen])
    if found is None:
        return None
    depths = np.full(len(uv), np.nan)
    depths[seen] = found
    return depths


def checked_weight(weight: float) -> float:
    """The depth weight (px per m) as a float; a ValueError unless finite and > 0."""
    if not (np.isfinite(weight) and weight > 0):
        raise ValueError(f"the depth weight must be finite and > 0 px/m, got {weight}")
    return float(weight)


def plane_depths(camera: PinholeCamera, uv: np.ndarray, point_W: np.ndarray,
                 normal_W: np.ndarray) -> np.ndarray | None:
    """Depth along the camera's axis (m) at which each pixel's ray (N x 2) meets the plane
    through ``point_W`` with normal ``normal_W``; None when a ray misses it (parallel, or
    the plane behind the camera)."""
    X_CW = camera.X_CW
    normal = X_CW.rotation().matrix() @ normal_W
    point = X_CW.multiply(np.asarray(point_W, dtype=float))
    rays = np.column_stack([(uv[:, 0] - camera.cx) / camera.fx,
                            (uv[:, 1] - camera.cy) / camera.fy, np.ones(len(uv))])
    facing = rays @ normal
    if np.any(np.abs(facing) < 1e-12):
        return None
    depths = float(normal @ point) / facing
    return depths if np.all(depths > 0) else None


def sampled_depths(depth_image: np.ndarray, uv: np.ndarray, near: float, far: float,
                   radius: int = DEPTH_WINDOW_RADIUS) -> np.ndarray:
    """The nearest depth in [near, far] (m) within ``radius`` px of each sample's pixel in
    a depth image (H x W); NaN where there is none (a hole, out of range, off the
    image)."""
    image = np.asarray(depth_image).reshape(depth_image.shape[0], depth_image.shape[1])
    height, width = image.shape
    # Only the K windows are read (not the whole image, every frame): K x (2r+1) x (2r+1).
    pixels = np.rint(np.asarray(uv, dtype=float)).astype(int)
    offsets = np.arange(-radius, radius + 1)
    rows = pixels[:, 1, None, None] + offsets[None, :, None]
    columns = pixels[:, 0, None, None] + offsets[None, None, :]
    inside = (rows >= 0) & (rows < height) & (columns >= 0) & (columns < width)
    values = image[np.clip(rows, 0, height - 1), np.clip(columns, 0, width - 1)].astype(float)
    valid = inside & np.isfinite(values) & (values >= near) & (values <= far)
    nearest = np.where(valid, values, np.inf).min(axis=(1, 2))
    return np.where(np.isfinite(nearest), nearest, np.nan)


def bilinear_depths(image: np.ndarray, points: np.ndarray, near: float,
                     far: float) -> np.ndarray:
    """Depths (m) at sub-pixel ``points`` (..., 2) by bilinear interpolation of the four
    pixels around each, NaN where one of them is invalid (outside [near, far], off the
    image): no blend of an object's depth with the background's."""
    height, width = image.shape
    u, v = points[..., 0], points[..., 1]
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - u0, v - v0
    total = np.zeros(u.shape)
    valid = np.ones(u.shape, bool)
    for du, dv, share in ((0, 0, (1 - fu) * (1 - fv)), (1, 0, fu * (1 - fv)),
                          (0, 1, (1 - fu) * fv), (1, 1, fu * fv)):
        rows, columns = v0 + dv, u0 + du
        inside = (rows >= 0) & (rows < height) & (columns >= 0) & (columns < width)
        value = image[np.clip(rows, 0, height - 1), np.clip(columns, 0, width - 1)]
        valid &= inside & np.isfinite(value) & (value >= near) & (value <= far)
        total += share * np.where(valid, value, 0.0)
    return np.where(valid, total, np.nan)


def seen_normals(uv: np.ndarray, closed: bool) -> np.ndarray:
    """Unit normals (K x 2) of a contour's samples (K x 2) whose hidden ones are NaN,
    each from its neighbours along its own seen stretch (one-sided at a stretch's ends,
    zero for a sample seen alone, NaN at a hidden one): a chord across a hidden stretch
    is no tangent of the outline. With nothing hidden, ``outward_normals``' (half window
    1)."""
    uv = np.asarray(uv, dtype=float)
    seen = np.all(np.isfinite(uv), axis=1)
    if seen.all():
        return outward_normals(uv, closed, half_window=1)
    normals = np.full(uv.shape, np.nan)
    if np.count_nonzero(seen) < 3:
        return normals
    index = np.arange(len(uv))
    ahead, behind = (np.roll(index, -1), np.roll(index, 1)) if closed else (
        np.minimum(index + 1, len(uv) - 1), np.maximum(index - 1, 0))
    ahead = np.where(seen[ahead], ahead, index)
    behind = np.where(seen[behind], behind, index)
    normals[seen] = chord_normals(uv[ahead], uv[behind], uv[seen] if closed else None)[seen]
    return normals


def inward_depths(depth_image: np.ndarray, uv: np.ndarray, closed: bool, near: float,
                  far: float, steps=INWARD_STEPS, tolerance: float = INWARD_TOLERANCE,
                  normals: np.ndarray | None = None) -> np.ndarray:
    """The object's own depth (m) at each sample: for a closed outline read at ``steps``
    px along its inward normal and extrapolated to the sample (a line fitted to the
    inverse depths: exact for a planar face), NaN unless every step is valid and within
    ``tolerance`` (relative) of the line; for a centre line (``closed`` False) the
    median of the valid depths ``ACROSS_STEPS`` px across it. ``normals``: the samples'
    (``seen_normals``; default ``outward_normals``'), NaN where one is zero."""
    image = np.asarray(depth_image, dtype=float).reshape(depth_image.shape[0],
                                                          depth_image.shape[1])
    uv = np.asarray(uv, dtype=float)
    normals = outward_normals(uv, closed, half_window=1) if normals is None else \
        np.asarray(normals, dtype=float)
    if not closed:
        across = np.asarray(ACROSS_STEPS)
        values = bilinear_depths(image, uv[:, None] + across[None, :, None] *
                                  normals[:, None], near, far)
        valid = np.isfinite(values)
        if valid.all():
            return np.median(values, axis=1)
        # The median of each row's valid depths (NaN where none is: a hole, invalid).
        return np.array([np.median(row[ok]) if ok.any() else np.nan
                         for row, ok in zip(values, valid, strict=True)])
    steps = np.asarray(steps, dtype=float)
    values = bilinear_depths(image, uv[:, None] - steps[None, :, None] * normals[:, None],
                              near, far)
    inverse = 1.0 / values
    design = np.column_stack([np.ones_like(steps), steps])
    fit = np.linalg.lstsq(design, np.nan_to_num(inverse).T, rcond=None)[0]  # (2, K)
    residual = np.abs(inverse - (design @ fit).T) / np.abs(fit[0])[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = 1.0 / fit[0]
        good = np.all(np.isfinite(values), axis=1) & np.all(residual <= tolerance, axis=1) \
            & (depth >= near) & (depth <= far) & np.any(normals != 0, axis=1)
    return np.where(good, depth, np.nan)


def repaired_depths(depths: np.ndarray, closed: bool,
                    max_invalid_fraction: float = MAX_INVALID_FRACTION) -> np.ndarray | None:
    """``depths`` with each NaN replaced by linear interpolation between its nearest valid
    neighbours along the contour (around it, for a closed contour); None when more than
    ``max_invalid_fraction`` of them, or all, are NaN."""
    depths = np.asarray(depths, dtype=float)
    invalid = ~np.isfinite(depths)
    if not invalid.any():
        return depths
    if invalid.all() or invalid.mean() > max_invalid_fraction:
        return None
    index = np.arange(depths.size)
    good = index[~invalid]
    if closed:  # around the contour: the valid samples repeated one period either side
        n = depths.size
        known = np.concatenate([good - n, good, good + n])
        values = np.tile(depths[good], 3)
    else:
        known, values = good, depths[good]
    repaired = depths.copy()
    repaired[invalid] = np.interp(index[invalid], known, values)
    return repaired


def curve_depths(camera: PinholeCamera, uv: np.ndarray, points_W: np.ndarray,
                 closed: bool = False) -> np.ndarray | None:
    """Depth along the camera's axis (m) of the point of a 3-D polyline (N x 3, world;
    ``closed``: its last point joined to its first) each pixel's ray (K x 2) passes
    closest to (by angle: the nearest in the image), on the segment it passes closest to;
    None when a point is behind the camera."""
    X_CW = camera.X_CW
    points = np.asarray(points_W, dtype=float)
    points = np.vstack([points, points[:1]]) if closed else points
    points = points @ X_CW.rotation().matrix().T + X_CW.translation()
    start, step = points[:-1], np.diff(points, axis=0)  # segments (S, 3)
    rays = np.column_stack([(uv[:, 0] - camera.cx) / camera.fx,
                            (uv[:, 1] - camera.cy) / camera.fy, np.ones(len(uv))])
    # The closest approach of the ray t r and each segment A + s d, s in [0, 1].
    a = np.sum(rays * rays, axis=1)[:, None]
    b = rays @ step.T
    c = np.sum(step * step, axis=1)[None, :]
    alpha, beta = rays @ start.T, np.sum(step * start, axis=1)[None, :]
    denominator = a * c - b * b
    t = np.where(denominator > 1e-15, (c * alpha - b * beta) / np.where(
        denominator > 1e-15, denominator, 1.0), alpha / a)
    s = np.clip(np.where(c > 1e-15, (b * t - beta) / np.where(c > 1e-15, c, 1.0), 0.0),
                0.0, 1.0)
    on_segment = start[None, :, :] + s[:, :, None] * step[None, :, :]  # (K, S, 3)
    depth = on_segment[:, :, 2]
    if np.any(depth <= 0):
        return None
    # The angle between the ray and the segment's point, as the image distance it makes.
    along = np.sum(on_segment * rays[:, None, :], axis=2) / a
    miss = np.linalg.norm(on_segment - along[:, :, None] * rays[:, None, :], axis=2) / depth
    return depth[np.arange(len(uv)), np.argmin(miss, axis=1)]


class CurveContourDepth(LeafSystem):
    """The exact RGB-D contour of an outline in space (a cable's centre line, a sponge's
    deformed top face: ``closed``).

    .. pydrake_system::

        name: CurveContourDepth
        input_ports:
        - contour
        - outline_points
        output_ports:
        - rgbd_contour

    ``contour``: the 2-D contour (2K, NaN: none; a NaN sample stays NaN);
    ``outline_points``: the outline's world points in order (3N,
    ``systems.object_points.ObjectPoints``). ``rgbd_contour`` (3K) as in the module, each
    depth from ``curve_depths``; NaN when the contour is.
    """

    def __init__(self, camera: PinholeCamera, num_samples: int, weight: float,
                 num_points: int, closed: bool = False):
        super().__init__()
        self._camera, self._weight = camera, checked_weight(weight)
        self._closed = bool(closed)
        self._contour_port = self.DeclareVectorInputPort("contour", 2 * num_samples)
        self._points_port = self.DeclareVectorInputPort("outline_points", 3 * num_points)
        self._output_port = self.DeclareVectorOutputPort(
            "rgbd_contour", 3 * num_samples, self._calc,
            {self._contour_port.ticket(), self._points_port.ticket()})

    def get_contour_input_port(self):
        return self._contour_port

    def get_outline_points_input_port(self):
        return self._points_port

    def get_rgbd_contour_output_port(self):
        return self._output_port

    def _calc(self, context, output):
        contour = np.asarray(self._contour_port.Eval(context), dtype=float)
        points = np.asarray(self._points_port.Eval(context), dtype=float).reshape(-1, 3)
        depths = None
        if np.all(np.isfinite(points)):
            depths = seen_depths(contour, lambda uv: curve_depths(self._camera, uv, points,
                                                                   self._closed))
        output.SetFromVector(rgbd_contour(contour, depths, self._weight))


class PlaneContourDepth(LeafSystem):
    """The exact RGB-D contour of an outline that lies in one plane of one body.

    .. pydrake_system::

        name: PlaneContourDepth
        input_ports:
        - contour
        - body_poses
        output_ports:
        - rgbd_contour

    ``contour``: the 2-D contour (2K, NaN: none); ``body_poses``: the plant's. The plane
    is ``X_BP``'s xy plane in body ``body_index`` (its z the normal). ``rgbd_contour``
    (3K) as in the module; NaN when the contour is, or a ray misses the plane.
    """

    def __init__(self, camera: PinholeCamera, num_samples: int, weight: float,
                 body_index: int, X_BP: RigidTransform):
        super().__init__()
        self._camera, self._weight = camera, checked_weight(weight)
        self._body, self._X_BP = int(body_index), X_BP
        self._contour_port = self.DeclareVectorInputPort("contour", 2 * num_samples)
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._output_port = self.DeclareVectorOutputPort(
            "rgbd_contour", 3 * num_samples, self._calc,
            {self._contour_port.ticket(), self._poses_port.ticket()})

    def get_contour_input_port(self):
        return self._contour_port

    def get_body_poses_input_port(self):
        return self._poses_port

    def get_rgbd_contour_output_port(self):
        return self._output_port

    def _calc(self, context, output):
        contour = np.asarray(self._contour_port.Eval(context), dtype=float)
        X_WP = self._poses_port.Eval(context)[self._body].multiply(self._X_BP)
        depths = seen_depths(contour, lambda uv: plane_depths(
            self._camera, uv, X_WP.translation(), X_WP.rotation().matrix()[:, 2]))
        output.SetFromVector(rgbd_contour(contour, depths, self._weight))


class ImageContourDepth(LeafSystem):
    """The RGB-D contour from a depth image.

    .. pydrake_system::

        name: ImageContourDepth
        input_ports:
        - contour
        - depth_image
        output_ports:
        - rgbd_contour
        - invalid_depths

    ``contour``: the 2-D contour (2K, NaN: none) extracted from the colour image of the
    same camera; ``depth_image``: ``ImageDepth32F`` (m; Drake's ``RgbdSensor``
    ``depth_image_32f``). ``rgbd_contour`` (3K) as in the module; ``invalid_depths`` how
    many samples had no valid depth (repaired, or the frame rejected). ``reading``: of
    ``DEPTH_READINGS``.
    """

    def __init__(self, num_samples: int, weight: float, closed: bool, depth_range,
                 max_invalid_fraction: float = MAX_INVALID_FRACTION,
                 reading: str = "nearest"):
        super().__init__()
        near, far = (float(value) for value in depth_range)
        if not 0 < near < far:
            raise ValueError(f"the depth range must be 0 < near < far m, got {depth_range}")
        if reading not in DEPTH_READINGS:
            raise ValueError(f"the depth reading must be one of {DEPTH_READINGS}, got "
                             f"{reading!r}")
        self._reading = reading
        self._weight, self._closed = checked_weight(weight), bool(closed)
        self._range = (near, far)
        self._max_invalid = float(max_invalid_fraction)
        self._contour_port = self.DeclareVectorInputPort("contour", 2 * num_samples)
        self._depth_port = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F()))
        tickets = {self._contour_port.ticket(), self._depth_port.ticket()}
        self._depths_cache = self.DeclareCacheEntry(
            "sampled depths", object_cache_producer(self._calc_depths), tickets)
        self._output_port = self.DeclareVectorOutputPort(
            "rgbd_contour", 3 * num_samples, self._calc, {self._depths_cache.ticket()})
        self._invalid_port = self.DeclareVectorOutputPort(
            "invalid_depths", 1, self._calc_invalid, {self._depths_cache.ticket()})

    def get_contour_input_port(self):
        return self._contour_port

    def get_depth_image_input_port(self):
        return self._depth_port

    def get_rgbd_contour_output_port(self):
        return self._output_port

    def get_invalid_depths_output_port(self):
        return self._invalid_port

    def _calc_depths(self, context, value):
        """The depths of the contour's seen samples (NaN at a hidden one: a sample NaN in
        the contour, ``systems.occlusion``), each read along its normal on its own seen
        stretch (``seen_normals``)."""
        uv = np.asarray(self._contour_port.Eval(context), dtype=float).reshape(-1, 2)
        seen = np.all(np.isfinite(uv), axis=1)
        depths = np.full(len(uv), np.nan)
        if np.count_nonzero(seen) >= 3:
            image = self._depth_port.Eval(context).data
            depths[seen] = sampled_depths(image, uv[seen], *self._range) \
                if self._reading == "nearest" else inward_depths(
                    image, uv[seen], self._closed, *self._range,
                    normals=seen_normals(uv, self._closed)[seen])
        value.set_value((depths, seen))

    def _calc(self, context, output):
        contour = self._contour_port.Eval(context)
        depths, seen = self._depths_cache.Eval(context)
        found = repaired_depths(depths[seen], self._closed, self._max_invalid) \
            if seen.any() else None
        full = None
        if found is not None:
            full = np.full(seen.size, np.nan)
            full[seen] = found
        output.SetFromVector(rgbd_contour(contour, full, self._weight))

    def _calc_invalid(self, context, output):
        depths, seen = self._depths_cache.Eval(context)
        output.SetFromVector([float(np.count_nonzero(~np.isfinite(depths[seen])) if seen.any()
                                    else seen.size)])
