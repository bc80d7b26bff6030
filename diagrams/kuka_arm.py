"""The KUKA arm option: a 7-DoF arm under planar or spatial end-effector control.

The pose command r becomes the gripper pose X_WG (``systems.gripper_pose``): planar,
r = (x, y, theta) is ``X_WG = [RotZ(theta), (x, y, height)]`` (tool pointing down);
spatial, r = (x, y, z, qw, qx, qy, qz) is X_WG itself. It is tracked by
Drake's ``DifferentialInverseKinematicsIntegrator`` (joint position and
velocity limits respected) on a controller model of the arm alone; its joint
positions (differentiated into a desired state) drive the plant's PD-controlled
joint actuators, with gravity compensation as feed-forward.
"""

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, Cylinder, ProximityProperties
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsIntegrator,
    DifferentialInverseKinematicsParameters,
    InverseKinematics,
)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Frame,
    ModelInstanceIndex,
    PdControllerGains,
    RigidBody,
    SpatialInertia,
)
from pydrake.solvers import Solve
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import MatrixGain, StateInterpolatorWithDiscreteDerivative

from diagrams.arm_models import ARMS, model_path
from systems.appearance import MARKER_RADIUS, MARKER_RGBA, TOOL_RGBA
from systems.gripper_pose import FramePose, PoseToTransform, pose_to_transform
from systems.pose_space import PLANAR, PoseSpace
from systems.ranges import Range, range_problems

TOOL_MASS = 0.5  # kg
FINGER_CLEARANCE = 0.004  # m, between the marker disc and the finger above it
#: |tool_reach| that puts the gripper and its marker out from under the wrist, so that a
#: camera above sees them: the wrist's radius (0.048 m), the marker's (0.012) and a margin.
MARKER_CLEAR_REACH = 0.07  # m


@dataclass
class Arm:
    """Scenario kind ``robot: !Arm {...}``: a 7-DoF KUKA arm under planar or spatial
    end-effector control (differential IK)."""

    kind: ClassVar[str] = "arm"
    model: str = "lwr4"  # lwr4 (KUKA LWR IV, as in the paper) | iiwa14
    base_position: list[float] = field(default_factory=lambda: [-0.55, 0.0, 0.0])
    base_yaw: float = 0.0  # rad about the table normal (0: the arm faces +x)
    tool_length: float = 0.10  # flange to gripper point, m
    # Horizontal offset of the gripper point from the flange axis along the flange's x
    # (an L-shaped tool), m; the wrist is then |tool_reach| from the gripper along the
    # gripper's x axis (negative: along -x). At least MARKER_CLEAR_REACH in magnitude puts
    # the gripper and its marker out from under the wrist, so a camera above sees them.
    tool_reach: float = 0.0
    diff_ik_time_step: float = 0.005  # s
    velocity_limit_fraction: float = 0.5  # of the arm's joint speed limits
    joint_centering_gain: float = 0.0  # pulls the null space towards seed_configuration
    position_gains: list[float] = field(
        default_factory=lambda: [1e5, 1e5, 5e4, 5e4, 1e4, 5e3, 5e3])  # N m / rad
    joint_inertia_estimates: list[float] = field(
        default_factory=lambda: [1.5, 1.5, 0.3, 0.3, 0.05, 0.03, 0.01])  # kg m^2, for damping
    damping_ratio: float = 1.0
    seed_configuration: list[float] = field(
        default_factory=lambda: [0.0, 1.02, 0.0, -1.555, 0.0, 0.566, 0.0])

    RANGES: ClassVar[dict[str, Range]] = {
        "base_position": Range(-10, 10, "m"),
        "base_yaw": Range(-10, 10, "rad"),
        "tool_length": Range(0, 1, "m", open_low=True),
        "tool_reach": Range(-1, 1, "m"),
        "diff_ik_time_step": Range(1e-4, 0.1, "s"),
        "velocity_limit_fraction": Range(0, 1, "of the joints' limits", open_low=True),
        "joint_centering_gain": Range(0, 1e3, ""),
        "position_gains": Range(0, 1e8, "N m/rad", open_low=True),
        "joint_inertia_estimates": Range(0, 1e3, "kg m^2", open_low=True),
        "damping_ratio": Range(0, 10, "", open_low=True),
        "seed_configuration": Range(-10, 10, "rad"),
    }

    @property
    def occlusion_radius(self) -> float:
        """How far (m) from the grasp point the arm may hide the object from a camera
        above: the wrist over a straight tool, the marker and finger of an L-shaped one."""
        return MARKER_RADIUS + 0.01 if self.marker_visible else 0.06

    @property
    def marker_visible(self) -> bool:
        """Whether a camera above sees the marker (an L-shaped tool)."""
        return abs(self.tool_reach) >= MARKER_CLEAR_REACH

    def problems(self) -> list[str]:
        problems = []
        if self.model not in ARMS:
            problems.append(f"arm model must be one of {sorted(ARMS)}, got {self.model!r}")
        if len(self.base_position) != 3:
            problems.append("arm base_position needs 3 values (x, y, z)")
        vectors = (self.position_gains, self.seed_configuration, self.joint_inertia_estimates)
        if any(len(v) != 7 for v in vectors):
            problems.append("arm gains, inertia estimates and seed configuration need 7 "
                            "values")
        return problems + range_problems(self, "robot.")

    def add_to(self, plant: MultibodyPlant, height: float, payload_mass: float,
               payload_inertia_zz: float, marker_height: float,
               pose_space: PoseSpace = PLANAR) -> "KukaArm":
        """The arm in ``plant``, commanded in ``pose_space``; its PD gains do not depend
        on the payload."""
        del payload_mass, payload_inertia_zz
        return KukaArm.add_to(plant, self, height, marker_height, pose_space)
# X_FG: gripper frame G (z up when the tool points down) from the flange frame F.
_R_FG = RotationMatrix.MakeYRotation(np.pi)


def _add_arm_model(plant: MultibodyPlant, config: Arm, name: str,
                   marker_height: float = 0.01) -> tuple[ModelInstanceIndex, RigidBody, Frame]:
    """Parse the arm, weld its base, weld a tool to the flange; returns (instance,
    tool body, gripper frame G at the tool centre point).

    With ``config.tool_reach`` = 0 the tool is a straight post under the flange (the
    green marker just under the flange, hidden by the wrist from above). With a reach,
    it is L-shaped: a post, then a finger along the flange's x (negative: -x) that puts
    G that far from the flange axis, and the marker is a flat green disc ``marker_height`` above
    G, under the finger, which crosses it whole so that from above the two visible
    halves keep the disc's centroid.
    """
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    (instance,) = parser.AddModels(str(model_path(config.model)))
    plant.RenameModelInstance(instance, name)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0", instance),
                     RigidTransform(RotationMatrix.MakeZRotation(config.base_yaw),
                                    np.asarray(config.base_position, dtype=float)))
    tool = plant.AddRigidBody(f"{name}_tool", instance, SpatialInertia.SolidBoxWithMass(
        TOOL_MASS, 0.06, 0.06, config.tool_length).Shift([0, 0, -0.5 * config.tool_length]))
    plant.WeldFrames(plant.GetFrameByName("flange", instance), tool.body_frame())
    L, reach = config.tool_length, config.tool_reach
    gripper = plant.AddFrame(FixedOffsetFrame(
        "gripper", tool.body_frame(), RigidTransform(_R_FG, [reach, 0, L])))
    if not plant.geometry_source_is_registered():
        return instance, tool, gripper
    if reach == 0:
        plant.RegisterVisualGeometry(tool, RigidTransform([0, 0, 0.5 * L]), Box(0.05, 0.05, L),
                                     f"{name}_tool_visual", TOOL_RGBA)
        plant.RegisterVisualGeometry(tool, RigidTransform([0, 0, 0.01]), Box(0.07, 0.07, 0.02),
                                     f"{name}_marker_visual", MARKER_RGBA)
        return instance, tool, gripper
    # Tool z points down from the flange; G is at z = L. Finger: 10 x 10 mm, its
    # underside FINGER_CLEARANCE above the marker, from the post to past the disc.
    finger_low = L - marker_height - FINGER_CLEARANCE
    finger_end = reach + np.copysign(MARKER_RADIUS + 0.005, reach)
    plant.RegisterVisualGeometry(
        tool, RigidTransform([0, 0, 0.5 * (finger_low - 0.01)]),
        Box(0.05, 0.05, finger_low - 0.01), f"{name}_tool_visual", TOOL_RGBA)
    plant.RegisterVisualGeometry(
        tool, RigidTransform([0.5 * finger_end, 0, finger_low - 0.005]),
        Box(abs(finger_end), 0.01, 0.01), f"{name}_tool_finger_visual", TOOL_RGBA)
    plant.RegisterVisualGeometry(
        tool, RigidTransform([reach, 0, L - marker_height]), Cylinder(MARKER_RADIUS, 0.001),
        f"{name}_marker_visual", MARKER_RGBA)
    return instance, tool, gripper


def add_gravity_feedforward(builder: DiagramBuilder, controller_plant: MultibodyPlant):
    """Gravity compensation for position-controlled joints: u = -B^-1 tau_g(q) on the
    controller's model of the robot (Drake's ``InverseDynamics`` in gravity-compensation
    mode, C++), added to the joints' PD torque; without it the arm sags by a few
    centidegrees at our PD gains, which biases every planar motion the servo commands.
    Returns (the input taking the robot's state [q; v], the actuation output)."""
    if controller_plant.num_actuators() != controller_plant.num_velocities():
        raise ValueError("gravity compensation needs one actuator per joint")
    dynamics = builder.AddNamedSystem("arm_gravity_compensation", InverseDynamics(
        controller_plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
    force = dynamics.get_output_port_generalized_force()
    B = controller_plant.MakeActuationMatrix()
    if not np.array_equal(B, np.eye(B.shape[0])):  # actuators not in joint order
        to_actuation = builder.AddNamedSystem("arm_gravity_actuation",
                                              MatrixGain(np.linalg.inv(B)))
        builder.Connect(force, to_actuation.get_input_port())
        force = to_actuation.get_output_port()
    return dynamics.get_input_port_estimated_state(), force


@dataclass
class KukaArm:
    """A 7-DoF arm in the plant, plus its controller model and control systems."""

    config: Arm
    model_instance: ModelInstanceIndex
    tool: RigidBody
    gripper_frame: Frame
    height: float  # of planar poses' gripper plane
    pose_space: PoseSpace = PLANAR
    controller_plant: MultibodyPlant | None = None
    diff_ik: DifferentialInverseKinematicsIntegrator | None = None
    interpolator: StateInterpolatorWithDiscreteDerivative | None = None
    controller_gripper: Frame | None = None

    @staticmethod
    def add_to(plant: MultibodyPlant, config: Arm, height: float, marker_height: float,
               pose_space: PoseSpace = PLANAR) -> "KukaArm":
        """Add the arm to ``plant`` (before Finalize) with PD gains on its actuators;
        ``marker_height``: of the marker disc above the gripper point (L-shaped tool);
        ``pose_space``: what its pose commands are (planar at ``height``, or spatial)."""
        instance, tool, gripper = _add_arm_model(plant, config, "arm", marker_height)
        kp = np.asarray(config.position_gains, dtype=float)
        inertia = np.asarray(config.joint_inertia_estimates, dtype=float)
        kd = 2.0 * config.damping_ratio * np.sqrt(kp * inertia)
        # (GetJointActuatorIndices(instance) is empty before Finalize: filter all.)
        actuators = [plant.get_mutable_joint_actuator(index)
                     for index in plant.GetJointActuatorIndices()
                     if plant.get_joint_actuator(index).model_instance() == instance]
        for i, actuator in enumerate(actuators):
            actuator.set_controller_gains(PdControllerGains(p=kp[i], d=kd[i]))
        return KukaArm(config, instance, tool, gripper, height, pose_space)

    @property
    def gripper_body(self) -> RigidBody:
        return self.tool

    def connect_pose_command(self, builder: DiagramBuilder, plant: MultibodyPlant) -> InputPort:
        """Add differential IK, interpolation and gravity compensation; returns the
        input port that takes the pose command r (planar or spatial)."""
        pose_input, joint_positions = self.add_differential_ik(builder)
        builder.Connect(plant.get_state_output_port(self.model_instance),
                        self.diff_ik.GetInputPort("robot_state"))
        builder.Connect(joint_positions, self.connect_joint_command(builder, plant))
        return pose_input

    def add_differential_ik(self, builder: DiagramBuilder) -> tuple[InputPort, OutputPort]:
        """Differential IK on a controller model of the arm alone: returns the input that
        takes the pose command and the output of joint position commands (one
        every ``diff_ik_time_step``). Also what a real arm is commanded with."""
        controller = MultibodyPlant(0.0)
        _, _, gripper = _add_arm_model(controller, self.config, "arm")
        controller.Finalize()
        nq = controller.num_positions()
        params = DifferentialInverseKinematicsParameters(nq, nq)
        params.set_joint_position_limits((controller.GetPositionLowerLimits(),
                                          controller.GetPositionUpperLimits()))
        velocity_limit = controller.GetVelocityUpperLimits() * self.config.velocity_limit_fraction
        params.set_joint_velocity_limits((-velocity_limit, velocity_limit))
        params.set_nominal_joint_position(np.asarray(self.config.seed_configuration, float))
        params.set_joint_centering_gain(self.config.joint_centering_gain * np.eye(nq))
        # A command far away asks for a velocity far beyond the limits; let diff IK go
        # there at the limited speed instead of declaring itself stuck.
        params.set_maximum_scaling_to_report_stuck(1e-6)
        diff_ik = builder.AddNamedSystem("arm_diff_ik", DifferentialInverseKinematicsIntegrator(
            controller, gripper, self.config.diff_ik_time_step, params,
            log_only_when_result_state_changes=True))
        to_transform = builder.AddNamedSystem("arm_pose_to_transform", PoseToTransform(
            self.height, self.pose_space))
        builder.Connect(to_transform.get_output_port(), diff_ik.GetInputPort("X_AE_desired"))
        self.controller_plant, self.diff_ik, self.controller_gripper = controller, diff_ik, gripper
        return to_transform.get_input_port(), diff_ik.get_output_port()

    def connect_joint_command(self, builder: DiagramBuilder, plant: MultibodyPlant) -> InputPort:
        """The plant side of a joint position command: interpolated into a desired state
        for the joints' PD, with gravity compensation as feed-forward; returns the input
        that takes the joint positions (7)."""
        nq = plant.num_positions(self.model_instance)
        interpolator = builder.AddNamedSystem("arm_desired_state",
                                              StateInterpolatorWithDiscreteDerivative(
            nq, self.config.diff_ik_time_step, True))
        state, actuation = add_gravity_feedforward(builder, self.gravity_model())
        builder.Connect(interpolator.get_output_port(),
                        plant.get_desired_state_input_port(self.model_instance))
        builder.Connect(plant.get_state_output_port(self.model_instance), state)
        builder.Connect(actuation, plant.get_actuation_input_port(self.model_instance))
        self.interpolator = interpolator
        return interpolator.get_input_port()

    def gravity_model(self) -> MultibodyPlant:
        """The arm alone (with its tool), for gravity compensation and kinematics."""
        if self.controller_plant is None:
            controller = MultibodyPlant(0.0)
            _, _, self.controller_gripper = _add_arm_model(controller, self.config, "arm")
            controller.Finalize()
            self.controller_plant = controller
        return self.controller_plant

    def connect_gripper_pose(self, builder: DiagramBuilder, plant: MultibodyPlant) -> OutputPort:
        """The measured pose of the gripper frame (planar: yaw in (-pi, pi])."""
        gripper = self.gripper_frame
        pose = builder.AddNamedSystem("arm_gripper_pose", FramePose(
            int(gripper.body().index()), gripper.GetFixedPoseInBodyFrame(), self.pose_space))
        builder.Connect(plant.get_body_poses_output_port(), pose.get_body_poses_input_port())
        return pose.get_pose_output_port()

    def solve_configuration(self, pose) -> np.ndarray:
        """Joint positions putting the gripper at pose r (global IK near the seed)."""
        controller = self.gravity_model()
        ik = InverseKinematics(controller)
        X_WG = pose_to_transform(pose, self.height, self.pose_space)
        world = controller.world_frame()
        ik.AddPositionConstraint(self.controller_gripper, np.zeros(3), world,
                                 X_WG.translation() - 1e-6, X_WG.translation() + 1e-6)
        ik.AddOrientationConstraint(self.controller_gripper, RotationMatrix(), world,
                                    X_WG.rotation(), 1e-6)
        seed = np.asarray(self.config.seed_configuration, dtype=float)
        ik.prog().AddQuadraticErrorCost(np.eye(seed.size), seed, ik.q())
        ik.prog().SetInitialGuess(ik.q(), seed)
        result = Solve(ik.prog())
        if not result.is_success():
            readable = np.round(self.pose_space.readable(pose), 4).tolist()
            what = "(x, y, z, roll, pitch, yaw)" if self.pose_space.spatial else \
                "(x, y, theta) with the tool pointing down"
            raise ValueError(f"the arm cannot reach the {self.pose_space.name} pose {readable} "
                             f"{what}: move the object or the arm base")
        return result.GetSolution(ik.q())

    def initialize(self, plant: MultibodyPlant | None, root_context, pose) -> None:
        """Put the arm at rest with the gripper at pose r, controllers in agreement
        (``plant`` None: a real arm, only the controllers are set; the arm must be
        there)."""
        q0 = self.solve_configuration(pose)
        if plant is not None:
            plant.SetPositions(plant.GetMyMutableContextFromRoot(root_context),
                               self.model_instance, q0)
        if self.diff_ik is not None:
            self.diff_ik.SetPositions(self.diff_ik.GetMyMutableContextFromRoot(root_context), q0)
        if self.interpolator is not None:
            self.interpolator.set_initial_position(
                self.interpolator.GetMyMutableContextFromRoot(root_context), q0)


@dataclass
class ContactArm:
    """A second KUKA arm fixed in the workspace, joints locked, as the contact of the
    paper's "move and shape" experiments (``contact_arm: {...}`` in a scenario): its
    straight tool is a post standing on the table at ``post_xy``, ``post_gap`` above it,
    with collision geometry (the arm's links have theirs from the model)."""

    model: str = "lwr4"
    base_position: list[float] = field(default_factory=lambda: [0.75, 0.0, 0.0])
    base_yaw: float = np.pi  # facing the robot across the table
    post_xy: list[float] = field(default_factory=lambda: [0.16, 0.0])
    post_gap: float = 0.005  # m between the post's end and the table
    tool_length: float = 0.15  # m, flange to the post's end
    friction: float = 0.5

    RANGES: ClassVar[dict[str, Range]] = {
        "base_position": Range(-10, 10, "m"), "base_yaw": Range(-10, 10, "rad"),
        "post_xy": Range(-10, 10, "m"), "post_gap": Range(0, 0.5, "m"),
        "tool_length": Range(0, 1, "m", open_low=True), "friction": Range(0, 10, ""),
    }

    def problems(self) -> list[str]:
        if self.model not in ARMS or len(self.base_position) != 3 or len(self.post_xy) != 2:
            return [f"contact_arm needs a model in {sorted(ARMS)}, a base_position (3) and "
                    "a post_xy (2)"]
        return range_problems(self, "contact_arm.")

    def add_to(self, plant: MultibodyPlant) -> "LockedArm":
        config = Arm(model=self.model, base_position=list(self.base_position),
                     base_yaw=self.base_yaw, tool_length=self.tool_length)
        instance, tool, gripper = _add_arm_model(plant, config, "contact_arm")
        proximity = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(self.friction, self.friction),
                           properties=proximity)
        L = self.tool_length
        plant.RegisterCollisionGeometry(tool, RigidTransform([0, 0, 0.5 * L]),
                                        Box(0.05, 0.05, L), "contact_arm_post", proximity)
        return LockedArm(KukaArm(config, instance, tool, gripper, self.post_gap),
                         np.array([*self.post_xy, self.base_yaw]))


@dataclass
class LockedArm:
    """The contact arm in a plant: posed by IK (tool down at the post) and locked in
    each new context."""

    arm: KukaArm
    pose: np.ndarray  # planar pose of the post's end

    def initialize(self, plant: MultibodyPlant, root_context) -> None:
        plant_context = plant.GetMyMutableContextFromRoot(root_context)
        plant.SetPositions(plant_context, self.arm.model_instance,
                           self.arm.solve_configuration(self.pose))
        for index in plant.GetJointIndices(self.arm.model_instance):
            joint = plant.get_joint(index)
            if joint.num_velocities() > 0:
                joint.Lock(plant_context)
