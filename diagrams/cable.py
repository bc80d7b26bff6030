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

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from pydrake.geometry import Cylinder
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Frame,
    ModelInstanceIndex,
    PdControllerGains,
    RevoluteJoint,
    RigidBody,
    SpatialInertia,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.cable_geometry import (
    arc_end_pose,
    arc_joint_angles,
    bending_spring_stiffnesses,
    segment_length,
)
from diagrams.objects import OBJECT_CLEARANCE, HeldObject
from systems.appearance import CABLE_RGBA
from systems.contour_sensor import ContourModel
from systems.ranges import Range, range_problems


@dataclass
class ChainCable:
    """What the cables share (not a scenario kind by itself): N rigid segments with
    bending springs EI, a connector at the held tip, quasi-static relaxation, the
    initial arc's curvature, the grasp's yaw and the reach clamp."""

    closed_contour: ClassVar[bool] = False
    #: The initial pose is the end of the initial arc (the scenario's is not used).
    own_initial_pose: ClassVar[bool] = True
    #: What a target pose puts into the table (messages).
    held_part: ClassVar[str] = "the held tip"
    #: Only a spatial servo moves it.
    spatial_only: ClassVar[bool] = False
    length: float = 0.5  # m
    radius: float = 0.006  # m
    num_segments: int = 20  # N
    bending_stiffness: float = 0.05  # EI, N m^2
    linear_density: float = 5e-3  # kg/m
    tip_mass: float = 0.05  # kg, the connector at the held tip (stiffens SAP's weld)
    relaxation_time: float = 0.007  # s
    initial_curvature: float = 2.0  # 1/m
    # The gripper's x axis relative to the cable's tangent at the held tip (pi: the
    # gripper faces back along the cable, e.g. when the cable lies beyond the gripper).
    grasp_yaw: float = 0.0
    # The servo keeps the held tip within this fraction of the length of the clamped
    # one (commands are clamped, WORKSPACE_LIMITED): beyond, the gripper stretches the
    # taut cable (commanded to 1.19 L it held it at 1.15 L) until the simulation fails.
    # 1.05: commanded there, the tips end 1.03 L apart; 1.02 clamped the way to one of
    # the 50 sweep targets (it stalled instead of converging).
    max_reach_fraction: float = 1.05

    RANGES: ClassVar[dict[str, Range]] = {
        "length": Range(0, 5, "m", open_low=True),
        "radius": Range(0, 0.1, "m", open_low=True),
        "num_segments": Range(2, 200, "segments: each adds a joint and a spring to every plant "
                                      "step"),
        "bending_stiffness": Range(0, 1e3, "N m^2", open_low=True),
        "linear_density": Range(0, 100, "kg/m", open_low=True),
        "tip_mass": Range(0, 10, "kg"),
        "relaxation_time": Range(1e-4, 1, "s"),
        "initial_curvature": Range(-1e3, 1e3, "1/m"),
        "grasp_yaw": Range(-10, 10, "rad"),
    }

    @property
    def characteristic_length(self) -> float:
        return float(self.length)

    def payload(self) -> tuple[float, float]:
        """The cable's tip load on the gripper is negligible."""
        return 0.0, 0.0

    def reach_problems(self) -> list[str]:
        if not (0.0 < self.max_reach_fraction <= 1.1 or self.max_reach_fraction == np.inf):
            return [f"{self.kind} max_reach_fraction must be in (0, 1.1], or .inf (no reach "
                    "clamp, the paper profile's)"]
        return []


@dataclass
class Cable(ChainCable):
    """Scenario kind ``object: !Cable {...}``: a cable discretized into N rigid segments
    joined by revolute joints about the table normal, with bending stiffness EI; left
    tip clamped to the table, right tip held by the gripper (a SAP weld constraint).

    The initial shape is a circular arc of curvature ``initial_curvature`` leaving the
    left tip at ``left_tip`` (x, y, heading); it is an exact equilibrium (pure end
    moment), and fixes the initial gripper pose. Quasi-static settling: each joint's
    spring-damper relaxes with time constant ``relaxation_time`` (stiffness-proportional
    damping) and the linear density is scaled down so inertia does not ring for
    longer than a servo period (statics do not depend on it).
    """

    kind: ClassVar[str] = "cable"
    left_tip: list[float] = field(default_factory=lambda: [-0.25, -0.05, 0.0])  # x, y, heading

    RANGES: ClassVar[dict[str, Range]] = {
        **ChainCable.RANGES, "left_tip": Range(-10, 10, "m, m, rad")}

    def rest_height(self) -> float:
        """Height of the centre line (and the gripper plane) above the table."""
        return OBJECT_CLEARANCE + self.radius

    def contour_height(self) -> float:
        """Height of the cable's top, where the camera sees its outline."""
        return self.rest_height() + self.radius

    def initial_gripper_pose(self, given) -> np.ndarray:
        """The end of the initial arc (the scenario's initial pose is not used)."""
        del given
        x, y, heading = arc_end_pose(self.left_tip, self.initial_curvature, self.length,
                                     self.num_segments)
        yaw = (heading + self.grasp_yaw + np.pi) % (2 * np.pi) - np.pi
        return np.array([x, y, yaw])

    def reach(self) -> tuple[np.ndarray, float]:
        """(centre, radius) of the disc the held tip may be commanded in: around the
        clamped tip, ``max_reach_fraction`` of the length."""
        return np.asarray(self.left_tip[:2], dtype=float), self.max_reach_fraction * self.length

    def problems(self) -> list[str]:
        problems = range_problems(self, "object.")
        if len(self.left_tip) != 3:
            problems.append("cable left_tip needs 3 values (x, y, heading)")
        return problems + self.reach_problems()

    def add_to(self, plant: MultibodyPlant, gripper: Frame, num_samples: int,
               initial_pose) -> HeldObject:
        """The cable in ``plant``, its right tip welded to ``gripper`` (the initial arc
        is set in each new context, so ``initial_pose`` is not needed)."""
        del initial_pose
        cable = CableBody.add_to(plant, self, self.rest_height())
        cable.hold_right_tip(plant, gripper.body(), gripper.GetFixedPoseInBodyFrame())
        return HeldObject(
            None, cable.contour_model(num_samples), connect=cable.connect_bending_springs,
            initialize=lambda plant, context: cable.set_initial_arc(
                plant, plant.GetMyMutableContextFromRoot(context)))


@dataclass(frozen=True)
class NodeJoint:
    """One revolute joint at each node of the chain: its name, its axis (the segment
    frame's, +x along the cable) and the stiffness it discretizes."""

    name: str
    axis: tuple[float, float, float]
    stiffness: str  # "bending" (EI) or "torsion" (GJ)


#: The planar cable: one joint about the table normal per node.
PLANAR_NODE = (NodeJoint("joint", (0.0, 0.0, 1.0), "bending"),)
#: The spatial cable: twist about the tangent, then bending about both normals.
SPATIAL_NODE = (NodeJoint("twist", (1.0, 0.0, 0.0), "torsion"),
                NodeJoint("bend_y", (0.0, 1.0, 0.0), "bending"),
                NodeJoint("bend_z", (0.0, 0.0, 1.0), "bending"))


@dataclass
class CableBody:
    """The cable in a plant: its segments and joints (``node`` joints per node, in order,
    node by node)."""

    config: ChainCable
    model_instance: ModelInstanceIndex
    segments: list[RigidBody]
    joints: list[RevoluteJoint]
    height: float
    node: tuple[NodeJoint, ...] = PLANAR_NODE

    @property
    def segment_length(self) -> float:
        return segment_length(self.config.length, self.config.num_segments)

    @staticmethod
    def add_to(plant: MultibodyPlant, config: Cable, height: float) -> "CableBody":
        """Add the planar cable (before Finalize), left tip clamped at ``config.left_tip``."""
        x, y, heading = np.asarray(config.left_tip, dtype=float)
        return CableBody.add_chain(plant, config, RigidTransform(
            RotationMatrix.MakeZRotation(heading), [x, y, height]), PLANAR_NODE)

    @staticmethod
    def add_chain(plant: MultibodyPlant, config, X_WClamp: RigidTransform,
                  node: tuple[NodeJoint, ...]) -> "CableBody":
        """Add a cable (before Finalize) whose left tip is clamped at ``X_WClamp`` (+x along
        the cable), ``node`` joints at each node, each with its spring-damper (a PD
        actuator: implicit in SAP). A node of several joints chains them through
        massless links (the segment's inertia makes the mass matrix regular)."""
        instance = plant.AddModelInstance("cable")
        N, h, r = config.num_segments, segment_length(config.length, config.num_segments), \
            config.radius
        mass = config.linear_density * h
        # Solid cylinder along x about its centre, shifted to the segment's start.
        inertia = SpatialInertia.SolidCylinderWithMass(mass, r, h, [1.0, 0.0, 0.0]).Shift(
            [-0.5 * h, 0.0, 0.0])
        clamp = plant.AddFrame(FixedOffsetFrame("cable_clamp", plant.world_frame(), X_WClamp,
                                                instance))
        stiffness = {"bending": bending_spring_stiffnesses(config.bending_stiffness,
                                                           config.length, N)}
        if any(joint.stiffness == "torsion" for joint in node):
            stiffness["torsion"] = bending_spring_stiffnesses(config.torsional_stiffness,
                                                              config.length, N)
        tip_inertia = SpatialInertia.SolidCylinderWithMass(
            mass + config.tip_mass, r, h, [1.0, 0.0, 0.0]).Shift([-0.5 * h, 0.0, 0.0])
        segments, joints = [], []
        X_SV = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), [0.5 * h, 0.0, 0.0])
        for i in range(N):
            body = plant.AddRigidBody(f"cable_segment_{i}", instance,
                                      tip_inertia if i == N - 1 else inertia)
            if plant.geometry_source_is_registered():
                plant.RegisterVisualGeometry(body, X_SV, Cylinder(r, h), f"cable_visual_{i}",
                                             CABLE_RGBA)
            parent = clamp if i == 0 else plant.AddFrame(FixedOffsetFrame(
                f"cable_end_{i - 1}", segments[-1].body_frame(), RigidTransform([h, 0, 0])))
            for j, kind in enumerate(node):
                child = body if j == len(node) - 1 else plant.AddRigidBody(
                    f"cable_link_{kind.name}_{i}", instance, SpatialInertia.Zero())
                joint = plant.AddJoint(RevoluteJoint(f"cable_{kind.name}_{i}", parent,
                                                     child.body_frame(), list(kind.axis)))
                actuator = plant.AddJointActuator(f"cable_{kind.stiffness}_{kind.name}_{i}",
                                                  joint)
                k = stiffness[kind.stiffness][i]
                # A torsion-free cable (GJ = 0) keeps the bending joints' damping on its
                # twist: undamped, the chain's tiny inertia about its axis would spin off.
                damped = k if k > 0 else stiffness["bending"][i]
                actuator.set_controller_gains(PdControllerGains(
                    p=k, d=config.relaxation_time * damped))
                joints.append(joint)
                parent = child.body_frame()
            segments.append(body)
        return CableBody(config, instance, segments, joints, float(X_WClamp.translation()[2]),
                         node)

    def hold_right_tip(self, plant: MultibodyPlant, gripper_body: RigidBody,
                       X_BG: RigidTransform) -> None:
        """Weld the right tip to the gripper frame G (pose ``X_BG`` in ``gripper_body``)."""
        X_SP = RigidTransform(RotationMatrix.MakeZRotation(self.config.grasp_yaw),
                              [self.segment_length, 0, 0])
        plant.AddWeldConstraint(self.segments[-1], X_SP, gripper_body, X_BG)

    def connect_bending_springs(self, builder: DiagramBuilder, plant: MultibodyPlant) -> None:
        """The springs' set-point: straight joints (zero angle, zero velocity)."""
        zero = builder.AddNamedSystem("cable_rest_shape", ConstantVectorSource(
            np.zeros(2 * len(self.joints))))
        builder.Connect(zero.get_output_port(),
                        plant.get_desired_state_input_port(self.model_instance))

    def joint_angles(self, plant: MultibodyPlant, plant_context) -> np.ndarray:
        return plant.GetPositions(plant_context, self.model_instance)

    def set_joint_angles(self, plant: MultibodyPlant, plant_context, angles) -> None:
        """Every joint's angle, node by node (``node`` joints each), at rest."""
        plant.SetPositions(plant_context, self.model_instance, np.asarray(angles, dtype=float))
        plant.SetVelocities(plant_context, self.model_instance, np.zeros(len(self.joints)))

    def set_initial_arc(self, plant: MultibodyPlant, plant_context) -> None:
        """The initial arc, bent about the clamp frame's z (the last joint of each node)."""
        angles = np.zeros((self.config.num_segments, len(self.node)))
        angles[:, -1] = arc_joint_angles(self.config.initial_curvature, self.config.length,
                                         self.config.num_segments)
        self.set_joint_angles(plant, plant_context, angles.ravel())

    def contour_model(self, num_samples: int) -> ContourModel:
        """The centre line's N + 1 vertices, left tip first (an open contour)."""
        bodies = [int(body.index()) for body in self.segments]
        p_BQ = np.zeros((self.config.num_segments + 1, 3))
        p_BQ[-1, 0] = self.segment_length  # the right tip, at the end of the last segment
        return ContourModel(np.array(bodies + bodies[-1:]), p_BQ, False, num_samples)
