"""Where the servo may command the robot (a safety net, not in the paper: commands are
clamped into it and the status says WORKSPACE_LIMITED): for planar poses a box of poses and
a disc of reachable grasp points; for spatial ones a box of positions, a largest tilt and a
yaw range about the initial orientation."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from systems.pose_space import (
    normalized_quaternion,
    quaternion_product,
    quaternion_rotation_vector,
    rotation_quaternion,
)


class PlanarWorkspace(NamedTuple):
    """Where the servo may command the robot: a box of planar poses (x, y, theta) and a
    disc of reachable grasp points (x, y) (a cable's held tip within its reach of the
    clamped one; unbounded by default)."""

    lower: np.ndarray
    upper: np.ndarray
    reach_center: np.ndarray = np.zeros(2)
    reach_radius: float = np.inf

    @staticmethod
    def of(workspace) -> PlanarWorkspace:
        """From None (unbounded), (lower, upper), (lower, upper, center, radius) or a
        PlanarWorkspace; a ValueError when it is malformed or empty."""
        if workspace is None:
            return PlanarWorkspace(np.full(3, -np.inf), np.full(3, np.inf))
        lower, upper, *reach = workspace
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        if lower.shape != (3,) or upper.shape != (3,) or np.any(lower >= upper):
            raise ValueError("workspace must be (lower, upper), 3 values each, lower < upper")
        center, radius = (np.zeros(2), np.inf) if not reach else (
            np.asarray(reach[0], dtype=float), float(reach[1]))
        if center.shape != (2,) or not np.all(np.isfinite(center)) or not radius > 0:
            raise ValueError("workspace reach needs a finite centre (x, y) and a radius > 0")
        return PlanarWorkspace(lower, upper, center, radius)

    def contains(self, pose: np.ndarray) -> bool:
        return bool(np.all(pose >= self.lower) and np.all(pose <= self.upper) and
                    np.hypot(*(pose[:2] - self.reach_center)) <= self.reach_radius * (1 + 1e-12))

    def clamp(self, command: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """``command`` moved into the workspace: into the box, onto the reach disc towards
        its centre, into the box again; ``fallback`` (a pose inside: the current one) in
        the rare corner where that still leaves the disc."""
        command = np.clip(command, self.lower, self.upper)
        offset = command[:2] - self.reach_center
        distance = float(np.hypot(*offset))
        if distance <= self.reach_radius:
            return command
        command[:2] = self.reach_center + offset * (self.reach_radius / distance)
        command = np.clip(command, self.lower, self.upper)
        return command if self.contains(command) else fallback.copy()


def swing_twist(q: np.ndarray) -> tuple[np.ndarray, float]:
    """A rotation (unit quaternion, w x y z) as a swing about a horizontal axis after a
    twist about world z: q = swing * twist. Returns (the swing's rotation vector, whose
    norm is the tilt of the z axis, rad; the twist angle in (-pi, pi])."""
    w, z = q[0], q[3]
    norm = float(np.hypot(w, z))
    if norm < 1e-12:  # a half turn about a horizontal axis: any twist, take none
        return quaternion_rotation_vector(q), 0.0
    twist = np.array([w, 0.0, 0.0, z]) / norm
    swing = quaternion_product(q, twist * [1.0, -1.0, -1.0, -1.0])
    return quaternion_rotation_vector(swing), float(quaternion_rotation_vector(twist)[2])


class SpatialWorkspace(NamedTuple):
    """Where the servo may command a spatial pose (x, y, z, qw, qx, qy, qz): a box of
    gripper positions, and orientations within ``max_tilt`` (rad) of the initial one's
    vertical and a yaw (the twist about world z from the initial orientation) in
    [yaw_lower, yaw_upper]; a clamped command keeps the direction of its tilt and yaw."""

    lower: np.ndarray
    upper: np.ndarray
    initial: np.ndarray  # the initial orientation (unit quaternion)
    max_tilt: float = np.pi
    yaw_lower: float = -np.pi
    yaw_upper: float = np.pi
    reach_center: np.ndarray = np.zeros(3)  # a ball of gripper positions (a cable's reach)
    reach_radius: float = np.inf

    @staticmethod
    def of(workspace, initial_orientation) -> SpatialWorkspace:
        """From None (unbounded), (lower, upper) positions, (lower, upper, max_tilt),
        (lower, upper, max_tilt, yaw_lower, yaw_upper) or that and (reach centre, reach
        radius), about ``initial_orientation``."""
        initial = normalized_quaternion(initial_orientation)
        if workspace is None:
            return SpatialWorkspace(np.full(3, -np.inf), np.full(3, np.inf), initial)
        if isinstance(workspace, SpatialWorkspace):
            return workspace
        lower, upper, *limits = workspace
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        if lower.shape != (3,) or upper.shape != (3,) or np.any(lower >= upper):
            raise ValueError("a spatial workspace needs (lower, upper) positions, 3 values "
                             "each, lower < upper")
        tilt, yaw_lower, yaw_upper = (list(limits) + [np.pi, -np.pi, np.pi][len(limits):])[:3]
        if not (0 < tilt <= np.pi and -np.pi <= yaw_lower < yaw_upper <= np.pi):
            raise ValueError(f"a spatial workspace needs a max tilt in (0, pi] and a yaw "
                             f"range within [-pi, pi], got {tilt}, [{yaw_lower}, {yaw_upper}]")
        center, radius = (np.zeros(3), np.inf) if len(limits) < 5 else (
            np.asarray(limits[3], dtype=float), float(limits[4]))
        if center.shape != (3,) or not np.all(np.isfinite(center)) or not radius > 0:
            raise ValueError("a spatial workspace reach needs a finite centre (x, y, z) and "
                             "a radius > 0")
        return SpatialWorkspace(lower, upper, initial, float(tilt), float(yaw_lower),
                                float(yaw_upper), center, radius)

    def _tilt_and_yaw(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        return swing_twist(quaternion_product(q, self.initial * [1.0, -1.0, -1.0, -1.0]))

    def contains(self, pose: np.ndarray) -> bool:
        swing, yaw = self._tilt_and_yaw(pose[3:])
        slack = 1e-12
        return bool(np.all(pose[:3] >= self.lower) and np.all(pose[:3] <= self.upper) and
                    np.linalg.norm(pose[:3] - self.reach_center) <=
                    self.reach_radius * (1 + 1e-12) and
                    np.linalg.norm(swing) <= self.max_tilt + slack and
                    self.yaw_lower - slack <= yaw <= self.yaw_upper + slack)

    def clamp(self, command: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """``command`` moved into the workspace: its position into the box, onto the
        reach ball towards its centre and into the box again, its tilt scaled down to
        ``max_tilt`` (same axis), its yaw clipped into the range; ``fallback`` (a pose
        inside: the current one) in the rare corner where the position still leaves the
        ball; a command inside unchanged."""
        if self.contains(command):
            return np.array(command, dtype=float)
        position = np.clip(command[:3], self.lower, self.upper)
        offset = position - self.reach_center
        distance = float(np.linalg.norm(offset))
        if distance > self.reach_radius:
            position = np.clip(self.reach_center + offset * (self.reach_radius / distance),
                               self.lower, self.upper)
            if np.linalg.norm(position - self.reach_center) > self.reach_radius * (1 + 1e-12):
                position = np.asarray(fallback[:3], dtype=float)
        swing, yaw = self._tilt_and_yaw(command[3:])
        tilt = float(np.linalg.norm(swing))
        if tilt > self.max_tilt:
            swing = swing * (self.max_tilt / tilt)
        yaw = float(np.clip(yaw, self.yaw_lower, self.yaw_upper))
        relative = quaternion_product(rotation_quaternion(swing),
                                      rotation_quaternion([0.0, 0.0, yaw]))
        q = normalized_quaternion(quaternion_product(relative, self.initial))
        return np.concatenate([position, q])
