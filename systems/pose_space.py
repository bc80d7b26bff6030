"""The servo's pose spaces: how a motion delta_r moves a pose r, and which motion took
one pose to another (the estimator's Delta_R), for any motion dimension m.

* ``PLANAR`` (m = 3): r = (x, y, theta), a motion is added to it (today's servo, bit for
  bit: ``step`` is ``r + delta_r`` and ``difference`` is ``b - a``).
* ``SPATIAL`` (m = 6): r = (x, y, z, qw, qx, qy, qz), the gripper's position and its
  orientation as a unit quaternion (world frame); a motion is a world-frame twist over one
  period, (dx, dy, dz, dwx, dwy, dwz): the position moves by (dx, dy, dz), the orientation
  by the rotation exp([dw]) applied in the world frame (R' = exp([dw]) R). No Euler angle
  anywhere: a pitch through +-90 deg is like any other. ``difference`` is the inverse
  (the twist log(R_b R_a^T)), so ``step(a, difference(a, b)) == b``.

Roll-pitch-yaw appears only in what a person reads (``result.json``: ``readable``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a * b of unit quaternions (w, x, y, z); columns of 4 x N arrays pairwise."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def rotation_quaternion(rotation_vector: np.ndarray) -> np.ndarray:
    """exp of a rotation vector (axis times angle, rad) as a unit quaternion (w, x, y, z);
    exact to round-off for small angles (the series of sin(x)/x)."""
    rotation_vector = np.asarray(rotation_vector, dtype=float)
    angle = float(np.linalg.norm(rotation_vector))
    half = 0.5 * angle
    # sin(half) / angle, by its series where the division loses digits.
    scale = 0.5 - half * half / 12.0 if angle < 1e-4 else np.sin(half) / angle
    return np.concatenate([[np.cos(half)], scale * rotation_vector])


def quaternion_rotation_vector(q: np.ndarray) -> np.ndarray:
    """log of a unit quaternion: the rotation vector (rad) of the shortest rotation, its
    angle in [0, pi] (q and -q are the same rotation); of each column of a 4 x N array."""
    q = np.asarray(q, dtype=float)
    vector_norm = np.sqrt((q[1:] * q[1:]).sum(axis=0))
    # angle / sin(angle / 2), signed as w (which turns -q into q): arctan2 is exact to
    # round-off as the norm -> 0 (the ratio -> 2 / |w|; the vector itself 0 at 0).
    angle = 2.0 * np.arctan2(vector_norm, np.abs(q[0]))
    return np.copysign(angle / np.maximum(vector_norm, 1e-300), q[0]) * q[1:]


def _conjugate_product_matrix() -> np.ndarray:
    """The 16 x 4 matrix P with (P b).reshape(4, 4) @ a == b * conj(a) for quaternions."""
    rows = np.empty((4, 4, 4))
    for j, unit in enumerate(np.eye(4)):
        for k, other in enumerate(np.eye(4) * [1.0, -1.0, -1.0, -1.0]):
            rows[:, j, k] = quaternion_product(unit, other)
    return rows.transpose(0, 2, 1).reshape(16, 4)


#: b * conj(a) (R_b R_a^T) of many quaternion pairs in one matrix product: the window's
#: differences every servo period cost a few numpy calls, not the product's 28.
_CONJUGATE_PRODUCT = _conjugate_product_matrix()


def normalized_quaternion(q: np.ndarray) -> np.ndarray:
    """q / |q|, with w >= 0 (one of the two quaternions of each rotation); a ValueError
    when q is not a finite nonzero 4-vector."""
    q = np.asarray(q, dtype=float)
    norm = float(np.linalg.norm(q)) if q.shape == (4,) else 0.0
    if not (np.isfinite(norm) and norm > 1e-9):
        raise ValueError(f"an orientation must be a finite nonzero quaternion, got {q}")
    q = q / norm
    return -q if q[0] < 0 else q


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """The 3 x 3 rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def roll_pitch_yaw(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad; R = Rz(yaw) Ry(pitch) Rx(roll), Drake's RollPitchYaw) of a
    unit quaternion: for people to read, never for the servo (singular at pitch +-90 deg,
    where it returns yaw 0 and the roll that makes up the rest)."""
    R = rotation_matrix(q)
    pitch = float(np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0])))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-9:  # gimbal lock: only roll -+ yaw is defined
        return np.array([float(np.arctan2(-R[1, 2], R[1, 1])), pitch, 0.0])
    return np.array([float(np.arctan2(R[2, 1], R[2, 2])), pitch,
                     float(np.arctan2(R[1, 0], R[0, 0]))])


def rpy_quaternion(rpy) -> np.ndarray:
    """The unit quaternion of roll, pitch, yaw (rad; R = Rz(yaw) Ry(pitch) Rx(roll))."""
    roll, pitch, yaw = np.asarray(rpy, dtype=float)
    q = quaternion_product(rotation_quaternion([0.0, 0.0, yaw]),
                           quaternion_product(rotation_quaternion([0.0, pitch, 0.0]),
                                              rotation_quaternion([roll, 0.0, 0.0])))
    return normalized_quaternion(q)


@dataclass(frozen=True)
class PoseSpace:
    """Poses of ``size`` numbers moved by motions of ``dimension`` m numbers."""

    name: str
    dimension: int  # m: the motion's (and the interaction matrix's columns') size
    size: int  # the pose vector's

    @property
    def spatial(self) -> bool:
        return self.name == "spatial"

    def step(self, pose: np.ndarray, motion: np.ndarray) -> np.ndarray:
        """The pose after ``motion`` (a world-frame twist over one period when spatial)."""
        pose, motion = np.asarray(pose, dtype=float), np.asarray(motion, dtype=float)
        if not self.spatial:
            return pose + motion
        q = quaternion_product(rotation_quaternion(motion[3:]), pose[3:])
        return np.concatenate([pose[:3] + motion[:3], normalized_quaternion(q)])

    def difference(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The motion from pose ``a`` to pose ``b`` (``step(a, difference(a, b)) == b``)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if not self.spatial:
            return b - a
        return self.differences(np.column_stack([a, b]))[:, 0]

    def differences(self, poses: np.ndarray) -> np.ndarray:
        """Consecutive motions (m x N-1) of poses given as columns (size x N)."""
        poses = np.asarray(poses, dtype=float)
        if not self.spatial:
            return np.diff(poses, axis=1)
        a, b = poses[:, :-1], poses[:, 1:]
        # R_b R_a^T column by column: b * conj(a).
        relative = ((_CONJUGATE_PRODUCT @ b[3:]).reshape(4, 4, -1) * a[3:]).sum(axis=1)
        return np.concatenate([b[:3] - a[:3], quaternion_rotation_vector(relative)])

    @property
    def dof_names(self) -> tuple[str, ...]:
        """The motion DoFs by name: translations along world x, y, z and rotations about
        them (a planar pose's theta is ``rz``)."""
        return ("x", "y", "z", "rx", "ry", "rz") if self.spatial else ("x", "y", "rz")

    def amplitudes(self, translation: float, rotation: float) -> np.ndarray:
        """Per-DoF amplitudes (m) of a translation and a rotation amplitude: (t, t, r)
        planar, (t, t, t, r, r, r) spatial (the paper's rule on every DoF)."""
        if self.spatial:
            return np.array([translation] * 3 + [rotation] * 3, dtype=float)
        return np.array([translation, translation, rotation], dtype=float)

    def validated(self, pose) -> np.ndarray:
        """``pose`` as a float array of this space (a spatial one's quaternion
        normalised); a ValueError naming what is wrong."""
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (self.size,) or not np.all(np.isfinite(pose)):
            what = "(x, y, theta)" if not self.spatial else "(x, y, z, qw, qx, qy, qz)"
            raise ValueError(f"a {self.name} pose must be {self.size} finite values {what}, "
                             f"got {pose}")
        if self.spatial:
            pose = np.concatenate([pose[:3], normalized_quaternion(pose[3:])])
        return pose

    def readable(self, pose: np.ndarray) -> np.ndarray:
        """The pose as a person reads it: (x, y, theta), or (x, y, z, roll, pitch, yaw)."""
        pose = np.asarray(pose, dtype=float)
        return pose if not self.spatial else np.concatenate([pose[:3], roll_pitch_yaw(pose[3:])])

    def error(self, pose: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Per-axis error of ``pose`` from ``target``: the motion that would take the target
        to the pose (m; metres and radians; a spatial one's rotation a world-frame vector)."""
        return self.difference(target, pose)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """How far pose ``b`` is from ``a``: (translation m, rotation rad), the planar
        angle wrapped into [-pi, pi) first."""
        motion = self.difference(a, b)
        if not self.spatial:
            turn = (motion[2] + np.pi) % (2.0 * np.pi) - np.pi
            return np.array([np.hypot(motion[0], motion[1]), abs(turn)])
        return np.array([np.linalg.norm(motion[:3]), np.linalg.norm(motion[3:])])


PLANAR = PoseSpace("planar", 3, 3)
SPATIAL = PoseSpace("spatial", 6, 7)
POSE_SPACES = {space.dimension: space for space in (PLANAR, SPATIAL)}


def pose_space(dimension: int) -> PoseSpace:
    """The pose space of motion dimension m (3 planar, 6 spatial)."""
    if dimension not in POSE_SPACES:
        raise ValueError(f"the motion dimension must be one of {sorted(POSE_SPACES)}, "
                         f"got {dimension}")
    return POSE_SPACES[dimension]
