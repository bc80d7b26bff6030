"""A cable in space (issue 26): far end clamped on a post above the table, near end held
by the arm, bending about both normals of its tangent and twisting about it.

The chain of ``diagrams.cable`` with three revolute joints per node (twist about the
tangent, bending about the segment's y and z), each with its spring-damper as a PD
actuator, implicit in SAP as for the planar cable. Torsion is *stiff, not free*: a
real cable's torsional rigidity GJ is of the order of its bending stiffness EI (a solid
isotropic rod: GJ = EI / (1 + nu), 0.77 EI for nu = 0.3), and a torsion-free model would
let the held tip turn about its tangent with no effect on the shape (a direction the
camera could never see, the servo's DoF list must then drop: ``servo.dofs``);
``torsional_stiffness: 0`` is that limit, for the experiments that ask. Unlike the
planar cable, gravity shapes this one: its linear density is a real cable's (50 g/m),
and its sag is part of the beam-theory checks (tests/test_cable_3d.py).

The initial shape is a circular arc leaving the clamp along the clamp frame's x, bent
about the clamp frame's z (an exact equilibrium without gravity; the weight sags it by
about a millimetre within the first frames); it fixes the initial gripper pose.
"""

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from pydrake.geometry import Cylinder
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame

from diagrams.cable import SPATIAL_NODE, CableBody, ChainCable
from diagrams.cable_geometry import arc_end_pose
from diagrams.objects import HeldObject
from systems.appearance import TOOL_RGBA
from systems.ranges import Range, range_problems

#: How far (m) the held tip may come to the table top: the cable's radius and this.
TABLE_MARGIN = 0.005


def clamp_transform(clamp) -> RigidTransform:
    """X_WC of the clamp frame (x, y, z, roll, pitch, yaw): +x along the cable."""
    clamp = np.asarray(clamp, dtype=float)
    return RigidTransform(RollPitchYaw(clamp[3:]), clamp[:3])


def arc_end_transform(clamp, curvature: float, length: float, num_segments: int,
                      grasp_yaw: float) -> RigidTransform:
    """X_WG of the gripper holding the end of the initial arc (bent about the clamp
    frame's z), turned by ``grasp_yaw`` about the tip's z."""
    x, y, heading = arc_end_pose([0.0, 0.0, 0.0], curvature, length, num_segments)
    X_CT = RigidTransform(RotationMatrix.MakeZRotation(heading), [x, y, 0.0])
    return clamp_transform(clamp).multiply(X_CT).multiply(
        RigidTransform(RotationMatrix.MakeZRotation(grasp_yaw)))


@dataclass
class Cable3d(ChainCable):
    """Scenario kind ``object: !Cable3d {...}``: a cable discretized into N rigid
    segments, three joints per node (twist, two bendings) with stiffnesses GJ and EI,
    its left tip clamped on a post at ``clamp`` (x, y, z, roll, pitch, yaw of the clamp
    frame, +x along the cable), its right tip held by the gripper (a SAP weld). A
    spatial servo's object (``servo.motion_dimension: 6``, an arm)."""

    kind: ClassVar[str] = "cable_3d"
    spatial_only: ClassVar[bool] = True
    torsional_stiffness: float = 0.0385  # GJ, N m^2 (EI / 1.3; 0: torsion free)
    linear_density: float = 0.05  # kg/m (a real cable's: gravity sags it)
    clamp: list[float] = field(default_factory=lambda: [0.25, -0.25, 0.15, 0.0, 0.0, 1.22])
    post_radius: float = 0.01  # m (drawn, and seen by the rendered camera)
    initial_curvature: float = 4.0  # 1/m, about the clamp frame's z

    RANGES: ClassVar[dict[str, Range]] = {
        **ChainCable.RANGES,
        "num_segments": Range(2, 100, "segments: each adds three joints and springs to "
                                      "every plant step"),
        "torsional_stiffness": Range(0, 1e3, "N m^2 (0: torsion free)"),
        "clamp": Range(-10, 10, "m, m, m, rad, rad, rad"),
        "post_radius": Range(0, 0.2, "m", open_low=True),
    }

    def rest_height(self) -> float:
        """The clamp's height (the cable hangs around it)."""
        return float(self.clamp[2])

    def contour_height(self) -> float:
        """The clamp's height: where a 2-D contour is drawn (the cable has no plane)."""
        return self.rest_height()

    def initial_gripper_pose(self, given) -> np.ndarray:
        """The end of the initial arc as x, y, z, roll, pitch, yaw (the scenario's
        initial pose is not used)."""
        del given
        X_WG = arc_end_transform(self.clamp, self.initial_curvature, self.length,
                                 self.num_segments, self.grasp_yaw)
        return np.concatenate([X_WG.translation(), RollPitchYaw(X_WG.rotation()).vector()])

    def reach(self) -> tuple[np.ndarray, float]:
        """(centre, radius) of the ball the held tip may be commanded in: around the
        clamp, ``max_reach_fraction`` of the length."""
        return np.asarray(self.clamp[:3], dtype=float), self.max_reach_fraction * self.length

    def lowest_height(self, X_WG: RigidTransform) -> float:
        """How high (m) the held tip's underside is above the table (the hanging cable's
        own shape is the plant's to know, not the pose's)."""
        return float(X_WG.translation()[2]) - self.radius - TABLE_MARGIN

    def problems(self) -> list[str]:
        if len(self.clamp) != 6:
            return ["cable_3d clamp needs 6 values (x, y, z, roll, pitch, yaw)"]
        problems = range_problems(self, "object.")
        if not problems and self.clamp[2] < self.radius + TABLE_MARGIN:
            problems.append(f"cable_3d clamp at z = {self.clamp[2]} m puts the post's top "
                            f"inside the table: it must be at least {self.radius + TABLE_MARGIN}"
                            " m above it")
        return problems + self.reach_problems()

    def add_to(self, plant: MultibodyPlant, gripper: Frame, num_samples: int,
               initial_pose) -> HeldObject:
        """The cable in ``plant`` on its post, its right tip welded to ``gripper``."""
        del initial_pose
        X_WC = clamp_transform(self.clamp)
        cable = CableBody.add_chain(plant, self, X_WC, SPATIAL_NODE)
        cable.hold_right_tip(plant, gripper.body(), gripper.GetFixedPoseInBodyFrame())
        if plant.geometry_source_is_registered():
            top = X_WC.translation()
            plant.RegisterVisualGeometry(
                plant.world_body(), RigidTransform([top[0], top[1], 0.5 * top[2]]),
                Cylinder(self.post_radius, top[2]), "cable_post_visual", TOOL_RGBA)
        return HeldObject(
            None, cable.contour_model(num_samples), connect=cable.connect_bending_springs,
            initialize=lambda plant, context: cable.set_initial_arc(
                plant, plant.GetMyMutableContextFromRoot(context)))
