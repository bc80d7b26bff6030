"""Planar XY-theta gantry: the fast robot option.

Two prismatic joints (world x, then y) and one revolute joint about the table
normal carry a gripper frame whose generalized positions are exactly the planar
pose r = (x, y, theta) the servo commands. Each joint is position-controlled by
the plant's own PD actuator (implicit in the discrete SAP solver, so stiff gains
are stable at a 1 ms step). Gravity is along -z, orthogonal to every joint axis,
so it needs no compensation here.
"""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from pydrake.geometry import Cylinder
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Frame,
    Joint,
    ModelInstanceIndex,
    PdControllerGains,
    PrismaticJoint,
    RevoluteJoint,
    RigidBody,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, Multiplexer

from systems.appearance import MARKER_RADIUS, MARKER_RGBA
from systems.pose_space import PLANAR, PoseSpace
from systems.ranges import Range, range_problems

GRIPPER_MASS = 0.2  # kg
SPATIAL_NEEDS_AN_ARM = ("the gantry moves in the plane (x, y, theta): a spatial servo "
                        "(servo.motion_dimension 6) needs robot: !Arm {...}")
_LINK_SIZE = 0.05  # m, inertia shape of carriages and gripper


@dataclass
class Gantry:
    """Scenario kind ``robot: !Gantry {...}``: a planar XY-theta gantry,
    position-controlled by the plant's PD actuators."""

    kind: ClassVar[str] = "gantry"
    natural_frequency: float = 150.0  # rad/s of each joint's PD loop
    damping_ratio: float = 1.0
    carriage_mass: float = 2.0  # kg, each carriage
    min_translational_stiffness: float = 2e4  # N/m, floor of the x, y position gains
    min_rotational_stiffness: float = 500.0  # N m / rad, floor of the theta position gain

    RANGES: ClassVar[dict[str, Range]] = {
        "natural_frequency": Range(0, 1e4, "rad/s: a stiffer loop than the 1 ms step resolves "
                                           "rings", open_low=True),
        "damping_ratio": Range(0, 10, "", open_low=True),
        "carriage_mass": Range(0, 1e3, "kg", open_low=True),
        "min_translational_stiffness": Range(0, 1e9, "N/m", open_low=True),
        "min_rotational_stiffness": Range(0, 1e9, "N m/rad", open_low=True),
    }

    @property
    def occlusion_radius(self) -> float:
        """How far (m) from the grasp point the robot may hide the object from a camera
        above: the marker disc."""
        return MARKER_RADIUS

    def problems(self) -> list[str]:
        return range_problems(self, "robot.")

    def add_to(self, plant: MultibodyPlant, height: float, payload_mass: float,
               payload_inertia_zz: float, marker_height: float,
               pose_space: PoseSpace = PLANAR) -> "GantryRobot":
        """The gantry in ``plant``: planar poses only (its joints are x, y, theta)."""
        if pose_space.spatial:
            raise ValueError(SPATIAL_NEEDS_AN_ARM)
        return GantryRobot.add_to(plant, self, height, payload_mass, payload_inertia_zz,
                                  marker_height)


@dataclass
class GantryRobot:
    """The gantry in a plant: its joints and gripper body."""

    model_instance: ModelInstanceIndex
    gripper_body: RigidBody
    joints: tuple[Joint, Joint, Joint]

    @property
    def gripper_frame(self) -> Frame:
        """Gripper frame G: z along the table normal, at the held point."""
        return self.gripper_body.body_frame()

    @staticmethod
    def add_to(plant: MultibodyPlant, config: Gantry, height: float,
               payload_mass: float, payload_inertia_zz: float,
               marker_height: float) -> "GantryRobot":
        """Add the gantry; its gripper frame moves in the plane z = ``height``.

        ``payload_mass`` and ``payload_inertia_zz`` (about the gripper axis) are the
        held object's, used to tune each joint's PD gains to ``natural_frequency``.
        The gantry itself is invisible (it would hang over the object from a frame
        outside the camera's view); its gripper carries the end-effector marker, a
        flat green disc centred ``marker_height`` above the grasp point.
        """
        instance = plant.AddModelInstance("gantry")
        unit = UnitInertia.SolidBox(_LINK_SIZE, _LINK_SIZE, _LINK_SIZE)

        def add_link(name, mass):
            return plant.AddRigidBody(name, instance, SpatialInertia(mass, np.zeros(3), unit))

        carriage_x = add_link("carriage_x", config.carriage_mass)
        carriage_y = add_link("carriage_y", config.carriage_mass)
        gripper = add_link("gripper", GRIPPER_MASS)
        if plant.geometry_source_is_registered():
            plant.RegisterVisualGeometry(gripper, RigidTransform([0.0, 0.0, marker_height]),
                                         Cylinder(MARKER_RADIUS, 0.001), "gantry_marker_visual",
                                         MARKER_RGBA)
        base = plant.AddFrame(FixedOffsetFrame("gantry_base", plant.world_frame(),
                                               RigidTransform([0.0, 0.0, height]), instance))
        joints = (
            plant.AddJoint(PrismaticJoint("gantry_x", base, carriage_x.body_frame(), [1, 0, 0])),
            plant.AddJoint(PrismaticJoint("gantry_y", carriage_x.body_frame(),
                                          carriage_y.body_frame(), [0, 1, 0])),
            plant.AddJoint(RevoluteJoint("gantry_theta", carriage_y.body_frame(),
                                         gripper.body_frame(), [0, 0, 1])),
        )
        moving_mass = GRIPPER_MASS + payload_mass
        effective_inertia = (2 * config.carriage_mass + moving_mass,
                             config.carriage_mass + moving_mass,
                             GRIPPER_MASS * unit[2, 2] + payload_inertia_zz)
        w, zeta = config.natural_frequency, config.damping_ratio
        # An elastic load (a held cable) adds stiffness, not inertia: keep the position
        # loops much stiffer than any such load.
        floors = (config.min_translational_stiffness, config.min_translational_stiffness,
                  config.min_rotational_stiffness)
        for joint, inertia, floor in zip(joints, effective_inertia, floors, strict=True):
            kp = max(inertia * w**2, floor)
            actuator = plant.AddJointActuator(f"{joint.name()}_motor", joint)
            actuator.set_controller_gains(PdControllerGains(
                p=kp, d=2.0 * zeta * np.sqrt(kp * inertia)))
        return GantryRobot(instance, gripper, joints)

    def connect_pose_command(self, builder: DiagramBuilder, plant: MultibodyPlant) -> InputPort:
        """Feed a planar pose command (with zero desired velocity) to the PD actuators;
        returns the input port that takes r = (x, y, theta)."""
        mux = builder.AddNamedSystem("gantry_desired_state", Multiplexer([3, 3]))
        zero_velocity = builder.AddNamedSystem("gantry_zero_velocity",
                                               ConstantVectorSource(np.zeros(3)))
        builder.Connect(zero_velocity.get_output_port(), mux.get_input_port(1))
        builder.Connect(mux.get_output_port(),
                        plant.get_desired_state_input_port(self.model_instance))
        return mux.get_input_port(0)

    def connect_gripper_pose(self, builder: DiagramBuilder, plant: MultibodyPlant) -> OutputPort:
        """The measured planar pose: the gantry's joint positions (theta unwrapped)."""
        split = builder.AddNamedSystem("gantry_positions", Demultiplexer([3, 3]))
        builder.Connect(plant.get_state_output_port(self.model_instance), split.get_input_port())
        return split.get_output_port(0)

    def initialize(self, plant: MultibodyPlant, root_context, pose) -> None:
        """Put the gantry at rest at planar pose r (x, y, theta)."""
        plant_context = plant.GetMyMutableContextFromRoot(root_context)
        plant.SetPositions(plant_context, self.model_instance, np.asarray(pose, dtype=float))
        plant.SetVelocities(plant_context, self.model_instance, np.zeros(3))
