"""The cable model is checked against beam theory, not assumed."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForce,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from diagrams.cable import Cable, CableBody
from diagrams.cable_geometry import (
    arc_end_pose,
    arc_joint_angles,
    segment_poses,
)
from diagrams.scenario import load_scenario
from diagrams.station import OpenLoop, make_station
from systems.contour_sampling import resample_polyline


def fit_circle_curvature(points: np.ndarray) -> float:
    """Algebraic (Kasa) least-squares circle fit; returns 1 / radius."""
    x, y = points[:, 0], points[:, 1]
    A = np.column_stack([x, y, np.ones_like(x)])
    b = x**2 + y**2
    cx2, cy2, c = np.linalg.lstsq(A, b, rcond=None)[0]
    cx, cy = cx2 / 2, cy2 / 2
    return 1.0 / np.sqrt(c + cx**2 + cy**2)


def test_discrete_arc_geometry():
    left = [0.1, -0.2, 0.3]
    angles = arc_joint_angles(2.0, 0.5, 20)
    poses = segment_poses(left, angles, 0.5)
    assert poses.shape == (21, 3)
    np.testing.assert_allclose(poses[0, :2], left[:2])
    np.testing.assert_allclose(poses[-1], arc_end_pose(left, 2.0, 0.5, 20))
    # Vertices of the discrete arc lie on a circle of curvature ~kappa.
    assert fit_circle_curvature(poses[1:, :2]) == pytest.approx(2.0, rel=2e-3)


def settle_cable_under_end_moment(config: Cable, moment: float, duration: float = 1.5):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=1e-3, discrete_contact_approximation="sap"), builder)
    cable = CableBody.add_to(plant, config, height=0.0)
    plant.Finalize()
    cable.connect_bending_springs(builder, plant)
    force = ExternallyAppliedSpatialForce()
    force.body_index = cable.segments[-1].index()
    force.p_BoBq_B = np.zeros(3)
    force.F_Bq_W = SpatialForce(tau=[0.0, 0.0, moment], f=np.zeros(3))
    source = builder.AddSystem(ConstantValueSource(AbstractValue.Make([force])))
    builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    cable.set_joint_angles(plant, plant.GetMyMutableContextFromRoot(context),
                           np.zeros(config.num_segments))
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(duration)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    angles = cable.joint_angles(plant, plant_context)
    return segment_poses(config.left_tip, angles, config.length), angles


@pytest.mark.parametrize("num_segments", [10, 20, 40])
def test_pure_end_moment_bends_the_cable_into_an_arc_of_curvature_M_over_EI(num_segments):
    # A thin-wire density (5 g/m): an explicit load on the free end of a nearly massless
    # chain is solved inaccurately by SAP (ill-conditioned; measured: the last joint of an
    # N = 80 chain turns 12x too far). Statics do not depend on density; the scene's light
    # cable, whose tip is welded to a heavy gripper, is checked in the clamped test below.
    config = Cable(num_segments=num_segments, left_tip=[0.0, 0.0, 0.0],
                         bending_stiffness=0.01, length=0.5, linear_density=5e-3,
                         tip_mass=0.0, relaxation_time=0.02)
    moment = 0.02  # N m -> kappa = M / EI = 2 1/m, about a quarter turn over 0.5 m
    poses, angles = settle_cable_under_end_moment(config, moment)
    kappa = fit_circle_curvature(poses[1:, :2])
    assert kappa == pytest.approx(moment / config.bending_stiffness, rel=0.02)
    # Every interior joint carries the same moment: uniform turning (the free end's last
    # joint excepted, see above), and the clamp joint turns half as much.
    np.testing.assert_allclose(angles[1:-1], angles[1], rtol=5e-3)
    assert angles[0] == pytest.approx(0.5 * angles[1], rel=5e-3)


def clamped_scenario():
    """The cable scene with a fixed layout (independent of the default scenario's)."""
    scenario = load_scenario("cable", robot="gantry")
    scenario.object.left_tip = [-0.35, -0.15, -0.7]
    scenario.object.initial_curvature = 4.0
    scenario.object.grasp_yaw = 0.0
    return scenario


def clamped_centre_line(num_segments: int, offset, settle: float = 1.0) -> np.ndarray:
    """World centre line (101 points) of the scene's cable, left tip clamped and right tip
    held by the gantry at initial pose + offset, after settling."""
    scenario = clamped_scenario()
    scenario.object.num_segments = num_segments
    loop = OpenLoop(make_station(scenario))
    loop.move_to(scenario.initial_pose_array() + np.asarray(offset), settle)
    plant = loop.station.plant
    plant_context = plant.GetMyContextFromRoot(loop.context)
    model = loop.station.held_object.contour_model
    vertices = np.array([plant.get_body(BodyIndex(int(b))).body_frame().CalcPoseInWorld(
        plant_context).multiply(p)[:2] for b, p in zip(model.body_indices, model.p_BQ,
                                                       strict=True)])
    return resample_polyline(vertices, 101, closed=False)


@pytest.mark.slow  # 3 s: the default suite keeps its minute
@pytest.mark.parametrize("offset", [[-0.08, 0.04, 0.5], [0.03, -0.05, -0.4]])
def test_clamped_clamped_equilibrium_converges_with_the_number_of_segments(offset):
    """Measured here (max deviation from N = 160): N = 10: 1.4-4.2 mm, 20: 0.35-1.7 mm,
    40: 0.24-0.72 mm, 80: 0.15-0.28 mm. The default N = 20 is within 2 mm (~1 px)."""
    reference = clamped_centre_line(80, offset)
    deviation = {N: np.linalg.norm(clamped_centre_line(N, offset) - reference, axis=1).max()
                 for N in (10, 20, 40)}
    assert deviation[10] > deviation[20] > deviation[40]
    assert deviation[20] < 2e-3
    # The held tip is where the gripper is (SAP weld), whatever N.
    scenario = clamped_scenario()
    np.testing.assert_allclose(reference[-1], (scenario.initial_pose_array() + offset)[:2],
                               atol=1e-4)
