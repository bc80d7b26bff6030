"""A planar cable: N rigid segments, revolute joints about the table normal.

Bending stiffness and damping act at each joint as the plant's PD-controlled
joint actuators with a zero set-point (u = -k q - c v). SAP integrates these
implicitly, so stiff, heavily damped joints are stable at a 1 ms step (a
``RevoluteSpring`` force element would be explicit). Damping is stiffness-
proportional, c = tau k, so every bending mode of the (nearly massless) chain
relaxes with the same time constant tau: quasi-static settling between servo
iterations. The left tip is clamped to the table by joint 0 (a pin plus the
clamp spring 2 EI / h); the right tip is welded to the gripper by a SAP weld
constraint, which keeps the plant's discrete solver consistent (SAP everywhere).
"""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Cylinder
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    ModelInstanceIndex,
    PdControllerGains,
    RevoluteJoint,
    RigidBody,
    SpatialInertia,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.cable_geometry import (
    arc_joint_angles,
    bending_spring_stiffnesses,
    segment_length,
)
from diagrams.scenario import CableConfig
from systems.contour_sensor import ContourModel

CABLE_COLOR = np.array([0.12, 0.12, 0.12, 1.0])  # dark: contrasts with the light table


@dataclass
class Cable:
    config: CableConfig
    model_instance: ModelInstanceIndex
    segments: list[RigidBody]
    joints: list[RevoluteJoint]
    height: float

    @property
    def segment_length(self) -> float:
        return segment_length(self.config.length, self.config.num_segments)

    @staticmethod
    def add_to(plant: MultibodyPlant, config: CableConfig, height: float) -> "Cable":
        """Add the cable (before Finalize), left tip clamped at ``config.left_tip``."""
        instance = plant.AddModelInstance("cable")
        N, h, r = config.num_segments, segment_length(config.length, config.num_segments), \
            config.radius
        mass = config.linear_density * h
        # Solid cylinder along x about its centre, shifted to the segment's start.
        inertia = SpatialInertia.SolidCylinderWithMass(mass, r, h, [1.0, 0.0, 0.0]).Shift(
            [-0.5 * h, 0.0, 0.0])
        x, y, heading = np.asarray(config.left_tip, dtype=float)
        clamp = plant.AddFrame(FixedOffsetFrame(
            "cable_clamp", plant.world_frame(),
            RigidTransform(RotationMatrix.MakeZRotation(heading), [x, y, height]), instance))
        stiffness = bending_spring_stiffnesses(config.bending_stiffness, config.length, N)
        tip_inertia = SpatialInertia.SolidCylinderWithMass(
            mass + config.tip_mass, r, h, [1.0, 0.0, 0.0]).Shift([-0.5 * h, 0.0, 0.0])
        segments, joints = [], []
        X_SV = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), [0.5 * h, 0.0, 0.0])
        for i in range(N):
            body = plant.AddRigidBody(f"cable_segment_{i}", instance,
                                      tip_inertia if i == N - 1 else inertia)
            if plant.geometry_source_is_registered():
                plant.RegisterVisualGeometry(body, X_SV, Cylinder(r, h), f"cable_visual_{i}",
                                             CABLE_COLOR)
            parent = clamp if i == 0 else plant.AddFrame(FixedOffsetFrame(
                f"cable_end_{i - 1}", segments[-1].body_frame(), RigidTransform([h, 0, 0])))
            joint = plant.AddJoint(RevoluteJoint(f"cable_joint_{i}", parent, body.body_frame(),
                                                 [0.0, 0.0, 1.0]))
            actuator = plant.AddJointActuator(f"cable_bending_{i}", joint)
            actuator.set_controller_gains(PdControllerGains(
                p=stiffness[i], d=config.relaxation_time * stiffness[i]))
            segments.append(body)
            joints.append(joint)
        return Cable(config, instance, segments, joints, height)

    def hold_right_tip(self, plant: MultibodyPlant, gripper_body: RigidBody,
                       X_BG: RigidTransform) -> None:
        """Weld the right tip to the gripper frame G (pose ``X_BG`` in ``gripper_body``)."""
        X_SP = RigidTransform(RotationMatrix.MakeZRotation(self.config.grasp_yaw),
                              [self.segment_length, 0, 0])
        plant.AddWeldConstraint(self.segments[-1], X_SP, gripper_body, X_BG)

    def connect_bending_springs(self, builder: DiagramBuilder, plant: MultibodyPlant) -> None:
        """The springs' set-point: straight joints (zero angle, zero velocity)."""
        zero = builder.AddNamedSystem("cable_rest_shape", ConstantVectorSource(
            np.zeros(2 * self.config.num_segments)))
        builder.Connect(zero.get_output_port(),
                        plant.get_desired_state_input_port(self.model_instance))

    def joint_angles(self, plant: MultibodyPlant, plant_context) -> np.ndarray:
        return plant.GetPositions(plant_context, self.model_instance)

    def set_joint_angles(self, plant: MultibodyPlant, plant_context, angles) -> None:
        plant.SetPositions(plant_context, self.model_instance, np.asarray(angles, dtype=float))
        plant.SetVelocities(plant_context, self.model_instance,
                            np.zeros(self.config.num_segments))

    def set_initial_arc(self, plant: MultibodyPlant, plant_context) -> None:
        self.set_joint_angles(plant, plant_context, arc_joint_angles(
            self.config.initial_curvature, self.config.length, self.config.num_segments))

    def contour_model(self, num_samples: int) -> ContourModel:
        """The centre line's N + 1 vertices, left tip first (an open contour)."""
        bodies = [int(body.index()) for body in self.segments]
        p_BQ = np.zeros((self.config.num_segments + 1, 3))
        p_BQ[-1, 0] = self.segment_length  # the right tip, at the end of the last segment
        return ContourModel(np.array(bodies + bodies[-1:]), p_BQ, False, num_samples)
