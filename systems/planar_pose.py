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
