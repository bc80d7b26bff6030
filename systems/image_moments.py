"""Image-moments visual servoing: the ``moments`` baseline (paper Sect. 5).

Chaumette (2004, T-RO, "Image moments: a general and useful set of features for
visual servoing"): the feature is the centroid (u_g, v_g) and the orientation
alpha = 1/2 atan2(2 mu_11, mu_20 - mu_02) of the region inside the contour, from
the moments of the contour polygon (Green's theorem), and the interaction matrix is
analytic. Chaumette's matrices are for a moving camera; here the camera is fixed
and the object moves in the table plane, so we write the same derivation for a
planar object motion r = (x, y, theta) about the grasp point g. With A the
image Jacobian of the table plane at the grasp point (d(u, v) / d(x, y), from the
*calibrated* camera: unlike ours this baseline needs the camera model) and p_g the
grasp point's pixel, an object point's pixel moves by

    dp = A (dx, dy) + dtheta A J A^-1 (p - p_g),      J = [[0, -1], [1, 0]],

so the centroid moves the same way and, for a plane parallel to the image (A a
scaled rotation or reflection, A J A^-1 = sigma J, sigma = sign det A), the
orientation by dalpha = sigma dtheta, which gives

    L = [[A, A J A^-1 (p_c - p_g)], [0, 0, sigma]].

For a tilted camera it is the first-order (affine) approximation at the grasp
point, as Chaumette's decoupling is for a parallel plane. Rigid objects only: the
moments of a cable's open centre line are not defined (there is no region).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector

from systems._framework import object_cache_producer
from systems.camera_model import PinholeCamera
from systems.contour_window import ContourWindow
from systems.servo_config import ServoConfig

_J = np.array([[0.0, -1.0], [1.0, 0.0]])


@dataclass(frozen=True)
class PolygonMoments:
    area: float  # m_00, pixels^2 (> 0)
    centroid: np.ndarray  # (u_g, v_g)
    mu20: float  # central moments, pixels^4
    mu02: float
    mu11: float


def polygon_moments(points: np.ndarray) -> PolygonMoments:
    """Moments up to order 2 of the region inside a closed polygon (N, 2), either
    orientation (Green's theorem, exact for the polygon)."""
    points = np.asarray(points, dtype=float)
    x, y = points[:, 0], points[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    m00 = 0.5 * cross.sum()
    if not np.isfinite(m00) or abs(m00) < 1e-9:
        raise ValueError("the contour encloses no area: its image moments are undefined")
    m10 = (cross * (x + xn)).sum() / 6.0
    m01 = (cross * (y + yn)).sum() / 6.0
    m20 = (cross * (x * x + x * xn + xn * xn)).sum() / 12.0
    m02 = (cross * (y * y + y * yn + yn * yn)).sum() / 12.0
    m11 = (cross * (x * yn + 2 * x * y + 2 * xn * yn + xn * y)).sum() / 24.0
    sign = np.sign(m00)  # a clockwise polygon gives every moment the opposite sign
    m00, m10, m01, m20, m02, m11 = (sign * m for m in (m00, m10, m01, m20, m02, m11))
    ug, vg = m10 / m00, m01 / m00
    return PolygonMoments(m00, np.array([ug, vg]), m20 - m00 * ug * ug, m02 - m00 * vg * vg,
                          m11 - m00 * ug * vg)


def moment_features(contour: np.ndarray) -> np.ndarray:
    """s = (u_g, v_g, alpha) of a closed contour c = [u1, v1, ...]; alpha in (-pi/2, pi/2]."""
    moments = polygon_moments(np.asarray(contour, dtype=float).reshape(-1, 2))
    alpha = 0.5 * np.arctan2(2.0 * moments.mu11, moments.mu20 - moments.mu02)
    return np.array([*moments.centroid, alpha])


def nearest_orientation(alpha: float, reference: float) -> float:
    """``alpha`` plus the multiple of pi closest to ``reference`` (an axis has no
    direction, so the orientation error must be taken modulo pi)."""
    return float(alpha + np.pi * np.round((reference - alpha) / np.pi))


def moments_interaction_matrix(plane_jacobian: np.ndarray, centroid: np.ndarray,
                               grasp_pixel: np.ndarray) -> np.ndarray:
    """The analytic L (3 x 3): d(u_g, v_g, alpha) / d(x, y, theta) (module docstring)."""
    A = np.asarray(plane_jacobian, dtype=float)
    det = np.linalg.det(A)
    if not abs(det) > 1e-12:
        raise ValueError("the table plane is seen edge-on: the image Jacobian is singular")
    L = np.zeros((3, 3))
    L[:2, :2] = A
    L[:2, 2] = A @ _J @ np.linalg.solve(A, np.asarray(centroid) - np.asarray(grasp_pixel))
    L[2, 2] = np.sign(det)
    return L


class ImageMomentsFeature(ContourWindow):
    """Centroid and orientation of the latest contour, and the analytic interaction matrix.

    .. pydrake_system::

        name: ImageMomentsFeature
        input_ports:
        - contour
        - target_contour
        - pose
        output_ports:
        - feature
        - target_feature
        - interaction_matrix
        - interaction_matrix_inverse
        - latest_contour
        - window_count
        - contour_valid

    ``feature`` s_i = (u_g, v_g, alpha) of the latest sampled contour;
    ``target_feature`` that of ``target_contour``, its alpha taken modulo pi
    nearest s_i's; ``interaction_matrix`` L (3 x 3, column-major) at the current
    ``pose`` (x, y, theta) of the grasp point, whose world point is (x, y,
    ``plane_height``) for the calibrated ``camera``, and its inverse. All zero
    before the first contour.
    """

    def __init__(self, config: ServoConfig, camera: PinholeCamera, plane_height: float):
        config = config.validated_copy()
        num_samples = config.num_samples
        super().__init__(num_samples, 1, config.period)
        self._camera, self._height = camera, plane_height
        self._target_port = self.DeclareVectorInputPort("target_contour", 2 * num_samples)
        self._pose_port = self.DeclareVectorInputPort("pose", 3)
        # The latest contour's moment features, once per window update (None before
        # the first contour).
        self._feature_cache = self.DeclareCacheEntry(
            "moment features", object_cache_producer(self._calc_features), self._window_tickets)
        self._feature_port = self.DeclareVectorOutputPort(
            "feature", 3, self._calc_feature, {self._feature_cache.ticket()})
        self._target_feature_port = self.DeclareVectorOutputPort(
            "target_feature", 3, self._calc_target_feature,
            {self._feature_cache.ticket(), self._target_port.ticket()})
        matrix_tickets = {self._feature_cache.ticket(), self._pose_port.ticket()}
        self._matrix_port = self.DeclareVectorOutputPort(
            "interaction_matrix", 9,
            lambda c, o: o.SetFromVector(self.interaction_matrix(c).ravel(order="F")),
            matrix_tickets)
        self._inverse_port = self.DeclareVectorOutputPort(
            "interaction_matrix_inverse", 9, self._calc_inverse, matrix_tickets)

    def get_target_contour_input_port(self):
        return self._target_port

    def get_pose_input_port(self):
        return self._pose_port

    def get_feature_output_port(self):
        return self._feature_port

    def get_target_feature_output_port(self):
        return self._target_feature_port

    def get_interaction_matrix_output_port(self):
        return self._matrix_port

    def get_interaction_matrix_inverse_output_port(self):
        return self._inverse_port

    def feature(self, context) -> np.ndarray | None:
        """s_i of the latest sampled contour, or None before the first one."""
        return self._feature_cache.Eval(context)

    def _calc_features(self, context, value):
        window = self.window(context)
        value.set_value(moment_features(window[:, -1]) if window.shape[1] else None)

    def interaction_matrix(self, context) -> np.ndarray:
        feature = self.feature(context)
        if feature is None:
            return np.zeros((3, 3))
        pose = np.asarray(self._pose_port.Eval(context), dtype=float)
        grasp = np.array([pose[0], pose[1], self._height])
        return moments_interaction_matrix(self._camera.plane_jacobian(grasp), feature[:2],
                                          self._camera.project(grasp)[0])

    def _calc_feature(self, context, output: BasicVector):
        feature = self.feature(context)
        output.SetFromVector(np.zeros(3) if feature is None else feature)

    def _calc_target_feature(self, context, output: BasicVector):
        target = np.asarray(self._target_port.Eval(context), dtype=float)
        if not np.all(np.isfinite(target)):
            raise ValueError("the target contour must be 2K finite pixel coordinates")
        target_feature = moment_features(target)
        feature = self.feature(context)
        if feature is not None:
            target_feature[2] = nearest_orientation(target_feature[2], feature[2])
        output.SetFromVector(target_feature)

    def _calc_inverse(self, context, output: BasicVector):
        L = self.interaction_matrix(context)
        output.SetFromVector((np.linalg.inv(L) if np.any(L) else L).ravel(order="F"))
