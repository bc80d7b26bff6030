"""Planar end-effector pose r = (x, y, theta) <-> full 3-D pose of the gripper.

The servo commands motions in the table plane (paper Sect. 6: two translations
and a rotation about the table normal, in the robot's base frame). The gripper
frame G has +z along the table normal; r maps to
``X_WG = [RotZ(theta), (x, y, height)]``.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import LeafSystem


def planar_to_transform(pose, height: float) -> RigidTransform:
    x, y, theta = np.asarray(pose, dtype=float)
    return RigidTransform(RotationMatrix.MakeZRotation(theta), [x, y, height])


def transform_to_planar(X_WG: RigidTransform) -> np.ndarray:
    """(x, y, yaw) of a pose; yaw is the rotation about world z."""
    yaw = RollPitchYaw(X_WG.rotation()).yaw_angle()
    return np.array([X_WG.translation()[0], X_WG.translation()[1], yaw])


class PlanarPoseToTransform(LeafSystem):
    """Planar pose command -> desired gripper pose X_WG at a fixed height.

    .. pydrake_system::

        name: PlanarPoseToTransform
        input_ports:
        - pose
        output_ports:
        - X_WG
    """

    def __init__(self, height: float):
        super().__init__()
        self._height = float(height)
        self._pose_port = self.DeclareVectorInputPort("pose", 3)
        self.DeclareAbstractOutputPort(
            "X_WG", lambda: AbstractValue.Make(RigidTransform()),
            lambda context, output: output.set_value(
                planar_to_transform(self._pose_port.Eval(context), self._height)),
            {self._pose_port.ticket()})


class FramePlanarPose(LeafSystem):
    """Measured planar pose r = (x, y, yaw) of a frame fixed in one body of a plant.

    .. pydrake_system::

        name: FramePlanarPose
        input_ports:
        - body_poses
        output_ports:
        - pose

    ``body_poses`` is a ``MultibodyPlant``'s body poses port (``X_WB`` per body);
    the frame is ``X_BF`` in body ``body_index``. yaw is in (-pi, pi] (no unwrapping:
    keep such a pose away from +-pi).
    """

    def __init__(self, body_index: int, X_BF: RigidTransform):
        super().__init__()
        self._body, self._X_BF = int(body_index), X_BF
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._pose_port = self.DeclareVectorOutputPort(
            "pose", 3, self._calc_pose, {self._poses_port.ticket()})

    def get_body_poses_input_port(self):
        return self._poses_port

    def get_pose_output_port(self):
        return self._pose_port

    def _calc_pose(self, context, output):
        X_WB = self._poses_port.Eval(context)[self._body]
        output.SetFromVector(transform_to_planar(X_WB.multiply(self._X_BF)))


class JointsPlanarPose(LeafSystem):
    """Planar pose r = (x, y, yaw) of a frame of a robot model from its joint positions
    (forward kinematics; e.g. a real arm's measured joints).

    .. pydrake_system::

        name: JointsPlanarPose
        input_ports:
        - positions
        output_ports:
        - pose
    """

    def __init__(self, plant, frame):
        super().__init__()
        self._plant, self._frame = plant, frame
        # Scratch space for the kinematics (no state: every output sets all positions).
        self._plant_context = plant.CreateDefaultContext()
        self._positions_port = self.DeclareVectorInputPort("positions", plant.num_positions())
        self._pose_port = self.DeclareVectorOutputPort(
            "pose", 3, self._calc_pose, {self._positions_port.ticket()})

    def get_positions_input_port(self):
        return self._positions_port

    def get_pose_output_port(self):
        return self._pose_port

    def _calc_pose(self, context, output):
        self._plant.SetPositions(self._plant_context, self._positions_port.Eval(context))
        output.SetFromVector(transform_to_planar(self._frame.CalcPoseInWorld(
            self._plant_context)))
