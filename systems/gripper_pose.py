"""The servo's pose vector r <-> the gripper's full pose X_WG, for either pose space.

Planar (paper Sect. 6: two translations and a rotation about the table normal, in the
robot's base frame): the gripper frame G has +z along the table normal and r = (x, y,
theta) maps to ``X_WG = [RotZ(theta), (x, y, height)]`` at the scene's fixed height.
Spatial: r = (x, y, z, qw, qx, qy, qz) is X_WG itself (position, unit quaternion), the
same gripper frame, so the planar pose (x, y, theta) is the spatial pose
(x, y, height, RotZ(theta)).
"""

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import LeafSystem

from systems.pose_space import PLANAR, PoseSpace, normalized_quaternion


def pose_to_transform(pose, height: float, space: PoseSpace = PLANAR) -> RigidTransform:
    """X_WG of pose vector r (``height``: the planar poses' z)."""
    pose = np.asarray(pose, dtype=float)
    if space.spatial:
        return RigidTransform(Quaternion(normalized_quaternion(pose[3:])), pose[:3])
    x, y, theta = pose
    return RigidTransform(RotationMatrix.MakeZRotation(theta), [x, y, height])


def transform_to_pose(X_WG: RigidTransform, space: PoseSpace = PLANAR) -> np.ndarray:
    """The pose vector of X_WG: (x, y, yaw), yaw the rotation about world z in (-pi, pi]
    (no unwrapping: keep a planar pose away from +-pi); or (x, y, z, qw, qx, qy, qz)."""
    p = X_WG.translation()
    if space.spatial:
        return np.concatenate([p, normalized_quaternion(X_WG.rotation().ToQuaternion().wxyz())])
    return np.array([p[0], p[1], RollPitchYaw(X_WG.rotation()).yaw_angle()])


class PoseToTransform(LeafSystem):
    """Pose command r -> desired gripper pose X_WG (planar ones at a fixed height).

    .. pydrake_system::

        name: PoseToTransform
        input_ports:
        - pose
        output_ports:
        - X_WG
    """

    def __init__(self, height: float, space: PoseSpace = PLANAR):
        super().__init__()
        self._height, self._space = float(height), space
        self._pose_port = self.DeclareVectorInputPort("pose", space.size)
        self.DeclareAbstractOutputPort(
            "X_WG", lambda: AbstractValue.Make(RigidTransform()),
            lambda context, output: output.set_value(pose_to_transform(
                self._pose_port.Eval(context), self._height, self._space)),
            {self._pose_port.ticket()})


class FramePose(LeafSystem):
    """Measured pose r of a frame fixed in one body of a plant.

    .. pydrake_system::

        name: FramePose
        input_ports:
        - body_poses
        output_ports:
        - pose

    ``body_poses`` is a ``MultibodyPlant``'s body poses port (``X_WB`` per body);
    the frame is ``X_BF`` in body ``body_index``.
    """

    def __init__(self, body_index: int, X_BF: RigidTransform, space: PoseSpace = PLANAR):
        super().__init__()
        self._body, self._X_BF, self._space = int(body_index), X_BF, space
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._pose_port = self.DeclareVectorOutputPort(
            "pose", space.size, self._calc_pose, {self._poses_port.ticket()})

    def get_body_poses_input_port(self):
        return self._poses_port

    def get_pose_output_port(self):
        return self._pose_port

    def _calc_pose(self, context, output):
        X_WB = self._poses_port.Eval(context)[self._body]
        output.SetFromVector(transform_to_pose(X_WB.multiply(self._X_BF), self._space))


class JointsPose(LeafSystem):
    """Pose r of a frame of a robot model from its joint positions (forward kinematics;
    e.g. a real arm's measured joints).

    .. pydrake_system::

        name: JointsPose
        input_ports:
        - positions
        output_ports:
        - pose
    """

    def __init__(self, plant, frame, space: PoseSpace = PLANAR):
        super().__init__()
        self._plant, self._frame, self._space = plant, frame, space
        # Scratch space for the kinematics (no state: every output sets all positions).
        self._plant_context = plant.CreateDefaultContext()
        self._positions_port = self.DeclareVectorInputPort("positions", plant.num_positions())
        self._pose_port = self.DeclareVectorOutputPort(
            "pose", space.size, self._calc_pose, {self._positions_port.ticket()})

    def get_positions_input_port(self):
        return self._positions_port

    def get_pose_output_port(self):
        return self._pose_port

    def _calc_pose(self, context, output):
        self._plant.SetPositions(self._plant_context, self._positions_port.Eval(context))
        output.SetFromVector(transform_to_pose(self._frame.CalcPoseInWorld(
            self._plant_context), self._space))
