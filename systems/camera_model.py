"""Pinhole camera model (intrinsics + eye-to-hand pose) shared by every sensor.

The servo itself never sees this model: the method is uncalibrated. The model is
what *simulates* the camera: the projected-contour sensor uses it to turn object
points into pixels, and the rendered camera (Drake ``RgbdSensor``) is configured
from the same object, so both sensors agree on what a pixel means.

Conventions (Drake's): the camera frame C has +z along the optical axis, +x to
the right of the image and +y down the image. Pixel (u, v) has u to the right
and v down; pixel centres sit at integer coordinates, (0, 0) being the centre of
the top-left pixel (OpenCV's convention), so the principal point of a centred
camera is ((w - 1) / 2, (h - 1) / 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.sensors import CameraInfo


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics (pixels) and world pose ``X_WC`` of an ideal pinhole camera."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    X_WC: RigidTransform

    def __post_init__(self):
        if self.width <= 0 or self.height <= 0:
            raise ValueError(
                f"camera image size must be positive, got {self.width}x{self.height}")
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(
                f"camera focal lengths must be positive, got fx={self.fx}, fy={self.fy}")

    @staticmethod
    def from_fov(width: int, height: int, horizontal_fov_deg: float,
                 X_WC: RigidTransform) -> PinholeCamera:
        """Square pixels, principal point at the image centre."""
        if not 0.0 < horizontal_fov_deg < 180.0:
            raise ValueError(
                f"horizontal field of view must be in (0, 180) degrees, got {horizontal_fov_deg}")
        f = 0.5 * width / np.tan(0.5 * np.radians(horizontal_fov_deg))
        return PinholeCamera(width, height, f, f, 0.5 * (width - 1), 0.5 * (height - 1), X_WC)

    def camera_info(self) -> CameraInfo:
        """The same camera as a Drake ``CameraInfo`` (for ``RgbdSensor``).

        Drake's renderer measures the principal point from the image's top-left
        *corner* (a pixel's centre at +0.5), ours from the top-left pixel's centre
        (OpenCV's ``findContours`` convention), hence the half-pixel shift. Measured:
        without it every extracted contour point sat 0.5 px off in u and v.
        """
        return CameraInfo(width=self.width, height=self.height, focal_x=self.fx,
                          focal_y=self.fy, center_x=self.cx + 0.5, center_y=self.cy + 0.5)

    @cached_property
    def X_CW(self) -> RigidTransform:
        """The world in the camera frame (computed once: every frame projects)."""
        return self.X_WC.inverse()

    @cached_property
    def _world_to_camera(self) -> tuple[np.ndarray, np.ndarray]:
        """(R_CW, p_CW): p_C = R_CW p_W + p_CW."""
        return self.X_CW.rotation().matrix(), self.X_CW.translation()

    def project(self, p_WQ: np.ndarray) -> np.ndarray:
        """Pixel coordinates (N, 2) of world points ``p_WQ`` (N, 3).

        Raises ValueError when a point is at or behind the camera plane, since
        such a point has no image and any number returned would be wrong.
        """
        p_WQ = np.asarray(p_WQ, dtype=float).reshape(-1, 3)
        R_CW, p_CW = self._world_to_camera
        p_CQ = p_WQ @ R_CW.T + p_CW
        depth = p_CQ[:, 2]
        if np.any(depth <= 1e-9):
            raise ValueError(
                "a contour point lies behind the camera (depth <= 0): check the camera pose "
                "and the object position in the scenario")
        uv = np.empty((p_CQ.shape[0], 2))
        uv[:, 0] = self.fx * p_CQ[:, 0] / depth + self.cx
        uv[:, 1] = self.fy * p_CQ[:, 1] / depth + self.cy
        return uv

    def plane_jacobian(self, p_WQ: np.ndarray) -> np.ndarray:
        """d(u, v) / d(x_W, y_W) (2 x 2) at the world point ``p_WQ``: how its pixel moves
        when the point slides on the horizontal plane through it."""
        R_CW, p_CW = self._world_to_camera
        x, y, z = R_CW @ np.asarray(p_WQ, dtype=float) + p_CW
        if z <= 1e-9:
            raise ValueError("the point lies behind the camera (depth <= 0)")
        d_uv_d_pC = np.array([[self.fx / z, 0.0, -self.fx * x / z**2],
                              [0.0, self.fy / z, -self.fy * y / z**2]])
        return (d_uv_d_pC @ R_CW)[:, :2]


def look_at(eye: np.ndarray, target: np.ndarray,
            up: np.ndarray = (0.0, 1.0, 0.0)) -> RigidTransform:
    """Camera pose ``X_WC`` at ``eye`` whose optical axis passes through ``target``.

    ``up`` is the world direction that appears towards the top of the image.
    With the default up = +y_W and a camera looking straight down, the image
    reads like a map: world +x to the right, world +y up.
    """
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("camera eye and target coincide: the optical axis is undefined")
    z /= np.linalg.norm(z)
    up = np.asarray(up, dtype=float)
    up_perp = up - np.dot(up, z) * z
    if np.linalg.norm(up_perp) < 1e-6:
        raise ValueError("camera 'up' direction is parallel to the optical axis; choose another")
    y = -up_perp / np.linalg.norm(up_perp)
    x = np.cross(y, z)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), eye)
