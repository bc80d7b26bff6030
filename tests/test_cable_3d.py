"""The cable in space (object: !Cable3d): its physics against beam theory in both bending
planes, in torsion and under its own weight, and the scene from the command line."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForce,
    MultibodyPlantConfig,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from diagrams.cable import SPATIAL_NODE, CableBody
from diagrams.cable_3d import Cable3d
from diagrams.scenario import load_scenario
from diagrams.simulate import main
from systems.camera_model import PinholeCamera
from systems.contour_depth import CurveContourDepth, curve_depths
from tests.test_cable_physics import fit_circle_curvature

GRAVITY = 9.81


def settled_cantilever(config: Cable3d, tip_torque=(0.0, 0.0, 0.0), gravity: bool = False,
                       duration: float = 1.5):
    """A cable clamped at the origin along +x, its other end free, under a torque on the
    free end (world frame, N m) and, if asked, gravity; its nodes (N + 1, 3) and joint
    angles (N, 3: twist, bend y, bend z) once settled."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=1e-3, discrete_contact_approximation="sap"), builder)
    if not gravity:
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    cable = CableBody.add_chain(plant, config, RigidTransform(), SPATIAL_NODE)
    plant.Finalize()
    cable.connect_bending_springs(builder, plant)
    force = ExternallyAppliedSpatialForce()
    force.body_index = cable.segments[-1].index()
    force.p_BoBq_B = np.zeros(3)
    force.F_Bq_W = SpatialForce(tau=np.asarray(tip_torque, dtype=float), f=np.zeros(3))
    source = builder.AddSystem(ConstantValueSource(AbstractValue.Make([force])))
    builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    h = cable.segment_length
    nodes = [body.body_frame().CalcPoseInWorld(context).translation()
             for body in cable.segments]
    nodes.append(cable.segments[-1].body_frame().CalcPoseInWorld(context).multiply([h, 0, 0]))
    angles = cable.joint_angles(plant, context).reshape(config.num_segments, 3)
    return np.array(nodes), angles


def light_cable(**overrides) -> Cable3d:
    """A thin-wire density (5 g/m), no connector: statics without inertia's conditioning
    (as the planar cable's end-moment test)."""
    return Cable3d(**{"length": 0.5, "bending_stiffness": 0.01, "torsional_stiffness": 0.01,
                      "linear_density": 5e-3, "tip_mass": 0.0, "relaxation_time": 0.02,
                      **overrides})


@pytest.mark.parametrize("axis, plane", [(2, (0, 1)),
                                         pytest.param(1, (0, 2), marks=pytest.mark.slow)])
def test_an_end_moment_bends_it_into_an_arc_of_curvature_M_over_EI_in_either_plane(axis, plane):
    """A pure end moment about z bends the cable in the x-y plane, about y in the x-z
    plane: an arc of curvature M / EI either way, with no twist and nothing out of the
    plane."""
    config = light_cable()
    moment = 0.02  # N m -> kappa = 2 1/m
    torque = np.zeros(3)
    torque[axis] = moment
    nodes, angles = settled_cantilever(config, torque)
    kappa = fit_circle_curvature(nodes[1:][:, list(plane)])
    assert kappa == pytest.approx(moment / config.bending_stiffness, rel=0.02)
    other = ({0, 1, 2} - set(plane)).pop()
    np.testing.assert_allclose(nodes[:, other], 0.0, atol=1e-6)
    np.testing.assert_allclose(angles[:, 0], 0.0, atol=1e-6)  # no twist


def test_an_end_torque_twists_it_by_T_L_over_GJ_and_bends_nothing():
    """T L / GJ over the length the joints discretize: each joint one segment's length
    centred on it, the clamp's half of one, the free end's last half segment rigid, so
    the chain twists by exactly T (L - h / 2) / GJ (0.24375 rad here, 0.25 continuous)."""
    config = light_cable()
    torque = 0.005  # N m about the tangent -> T L / GJ = 0.25 rad
    nodes, angles = settled_cantilever(config, (torque, 0.0, 0.0))
    twist = angles[:, 0].sum()
    h = config.length / config.num_segments
    assert twist == pytest.approx(torque * (config.length - 0.5 * h) /
                                  config.torsional_stiffness, rel=1e-3)
    np.testing.assert_allclose(nodes[:, 1:], 0.0, atol=1e-6)  # straight
    np.testing.assert_allclose(angles[:, 1:], 0.0, atol=1e-6)


@pytest.mark.parametrize("num_segments", [10, 20, pytest.param(40, marks=pytest.mark.slow)])
def test_its_own_weight_sags_the_free_end_by_q_L4_over_8_EI(num_segments):
    """A horizontal cantilever under its own weight q = rho g: the free end sags by
    q L^4 / (8 EI) (small deflection: EI 0.5 N m^2, 7.7 mm of 50 cm), in the vertical plane
    only; the discrete chain approaches it as 1 / N^2 (measured: N = 10 0.98 % above,
    20 0.23 %, 40 0.044 %, 80 0.002 % below)."""
    config = Cable3d(num_segments=num_segments, bending_stiffness=0.5,
                     torsional_stiffness=0.4, tip_mass=0.0, relaxation_time=0.01)
    nodes, _ = settled_cantilever(config, gravity=True)
    q = config.linear_density * GRAVITY
    expected = q * config.length ** 4 / (8.0 * config.bending_stiffness)
    assert -nodes[-1, 2] == pytest.approx(expected, rel=1.5 / num_segments ** 2)
    np.testing.assert_allclose(nodes[:, 1], 0.0, atol=1e-7)


def test_the_scene_starts_on_its_arc_at_the_clamp_held_where_the_arc_ends():
    """The station of cable_3d: the nodes leave the post's clamp on the initial arc (the
    arm holds its end), and in the first frame the weight has sagged it by about a
    millimetre, not more (the clamped-clamped beam: q L^4 / (384 EI) = 1.6 mm for a straight
    span)."""
    from diagrams.station import OpenLoop, make_station

    scenario = load_scenario("cable_3d")
    loop = OpenLoop(make_station(scenario))
    nodes = loop.read("object_points").reshape(-1, 3)
    config = scenario.object
    np.testing.assert_allclose(nodes[0], config.clamp[:3], atol=1e-9)
    np.testing.assert_allclose(nodes[-1], scenario.initial_pose_array()[:3], atol=1e-3)
    np.testing.assert_allclose(nodes[:, 2], config.clamp[2], atol=1e-6)  # the arc, level
    loop.move_to(scenario.initial_pose_array(), scenario.servo.period)
    sag = config.clamp[2] - loop.read("object_points").reshape(-1, 3)[:, 2]
    assert 0.0 < sag.max() < 3e-3


@pytest.mark.parametrize("flags, message", [
    (["--target-offset", "-0.2955", "0.2147", "-0.12", "0", "0", "0"],
     "beyond 0.525 m of [0.25, -0.25, 0.15] (the held object's reach)"),
    (["--set", "object.clamp=[0.25, -0.25, 0.002, 0, 0, 1.22]"], "inside the table"),
    (["--set", "servo.motion_dimension=3", "--target-offset", "0", "0", "0.1"],
     "needs a spatial servo"),
    (["--set", "object.clamp=[1, 2]"], "clamp needs 6 values"),
    (["--set", "workspace.lower=[-0.3, -0.3, -0.1]", "--target-offset", "0", "0", "-0.15",
      "0", "0", "0"], "puts the held tip 11 mm into the table"),
])
def test_bad_scenes_are_one_line_errors(tmp_path, capsys, flags, message):
    """A target that would stretch the cable beyond its length, a post inside the table,
    a planar servo for a hanging cable, a malformed clamp, a held tip under the table:
    exit 2, one line, nothing run."""
    with pytest.raises(SystemExit) as stop:
        main(["--scenario", "cable_3d", "--output", str(tmp_path / "out"), "--quiet", *flags])
    assert stop.value.code == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and message in error, error
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize("contour, shape_mm", [("2d", 10.0), ("rgbd", 1.0)])
def test_the_default_scene_converges_with_its_cable_on_the_target(tmp_path, contour, shape_mm):
    """``--scenario cable_3d --output DIR`` (its default 6-DoF target: lift 3 cm, shift,
    tilt and turn): converged, every sample within the projected sensor's 2 px, and the
    cable itself near its target shape at every node: 2-D 5.3 mm measured (the contour
    leaves the depth along the camera's rays to the perspective), RGB-D 0.10 mm."""
    assert main(["--scenario", "cable_3d", "--contour", contour, "--output", str(tmp_path),
                 "--quiet"]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["status"] == "converged"
    assert result["final_max_sample_error_px"] <= result["max_sample_error_bound_px"] == 2.0
    assert result["final_shape_error_mm"]["max"] < shape_mm


def resampled(points: np.ndarray, count: int) -> np.ndarray:
    """``count`` points evenly spaced by arc length along a 3-D polyline."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    along = np.linspace(0.0, arc[-1], count)
    return np.column_stack([np.interp(along, arc, points[:, j]) for j in range(3)])


def hanging_centre_line(num_segments: int, offset) -> np.ndarray:
    """The scene's cable (``num_segments``) with the arm at the initial pose + ``offset``,
    settled for 1 s: its centre line at 101 points."""
    from diagrams.station import OpenLoop, make_station

    scenario = load_scenario("cable_3d")
    scenario.object.num_segments = num_segments
    loop = OpenLoop(make_station(scenario))
    loop.move_to(scenario.target_pose(np.asarray(offset, dtype=float)), 1.0)
    return resampled(loop.read("object_points").reshape(-1, 3), 101)


@pytest.mark.slow
def test_the_hanging_equilibrium_converges_with_the_number_of_segments():
    """Clamped on its post, held by the arm at the default target (lifted, tilted and
    turned), sagging: the largest deviation from N = 80 measured N = 10: 8.1 mm, 20:
    3.5 mm, 40: 1.5 mm (another target: 3.1, 1.1, 0.36 mm). The default N = 20 is within
    4 mm: the modelling error of the shape the servo compares with itself."""
    offset = [-0.03, -0.02, 0.03, 0.1, -0.15, 0.3]
    reference = hanging_centre_line(80, offset)
    deviation = {N: 1e3 * np.linalg.norm(hanging_centre_line(N, offset) - reference,
                                         axis=1).max() for N in (10, 20, 40)}
    assert deviation[10] > deviation[20] > deviation[40]
    assert deviation[20] < 4.0, deviation


def distance_to_polyline(point: np.ndarray, nodes: np.ndarray) -> float:
    start, step = nodes[:-1], np.diff(nodes, axis=0)
    s = np.clip(np.sum((point - start) * step, axis=1) / np.sum(step * step, axis=1), 0, 1)
    return float(np.linalg.norm(start + s[:, None] * step - point, axis=1).min())


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2 ** 31), st.integers(2, 30))
def test_curve_depths_are_the_depths_of_the_polyline_points_that_project_there(seed, count):
    """Points on a random 3-D polyline in front of a tilted camera: the depth read at each
    one's pixel puts a point on the polyline (its own, or another segment's where two
    cross in the image: either is what the camera sees there); pixels of the straight
    polyline (one segment) get exactly their own point's depth."""
    camera = PinholeCamera.from_fov(640, 480, 60.0, RigidTransform(
        RotationMatrix.MakeXRotation(2.5), [0.3, -0.4, 0.8]))
    rng = np.random.default_rng(seed)
    nodes = np.array([0.2, 0.1, 0.1]) + rng.uniform(-0.15, 0.15, (count, 3))
    segment = rng.integers(0, count - 1, 12)
    along = rng.uniform(0.0, 1.0, 12)[:, None]
    points = nodes[segment] + along * (nodes[segment + 1] - nodes[segment])
    uv = camera.project(points)
    found = curve_depths(camera, uv, nodes)
    rays = np.column_stack([(uv[:, 0] - camera.cx) / camera.fx,
                            (uv[:, 1] - camera.cy) / camera.fy, np.ones(len(uv))])
    seen = camera.X_WC.multiply((found[:, None] * rays).T).T  # back in the world
    for point in seen:
        assert distance_to_polyline(point, nodes) < 1e-9
    if count == 2:
        X_CW = camera.X_WC.inverse()
        depths = (points @ X_CW.rotation().matrix().T + X_CW.translation())[:, 2]
        np.testing.assert_allclose(found, depths, rtol=1e-12)


def test_the_cables_rgbd_contour_is_nan_without_a_contour_and_exact_with_one():
    """CurveContourDepth, the Drake way (FixValue, Eval): a contour and the nodes give
    (u, v, w d); a NaN contour or NaN nodes give NaN (the servo holds), never a crash."""
    camera = PinholeCamera.from_fov(640, 480, 60.0, RigidTransform(
        RotationMatrix.MakeXRotation(2.5), [0.3, -0.4, 0.8]))
    nodes = np.array([[0.1, 0.0, 0.1], [0.2, 0.05, 0.12], [0.3, 0.0, 0.15]])
    uv = camera.project(np.array([[0.15, 0.025, 0.11], [0.25, 0.025, 0.135], nodes[2]]))
    system = CurveContourDepth(camera, 3, 250.0, 3)
    context = system.CreateDefaultContext()
    system.get_outline_points_input_port().FixValue(context, nodes.ravel())
    system.get_contour_input_port().FixValue(context, uv.ravel())
    value = system.get_rgbd_contour_output_port().Eval(context)
    np.testing.assert_allclose(value[:6], uv.ravel())
    np.testing.assert_allclose(value[6:], 250.0 * curve_depths(camera, uv, nodes))
    system.get_contour_input_port().FixValue(context, np.full(6, np.nan))
    assert np.isnan(system.get_rgbd_contour_output_port().Eval(context)).all()
    system.get_contour_input_port().FixValue(context, uv.ravel())
    system.get_outline_points_input_port().FixValue(context, np.full(9, np.nan))
    assert np.isnan(system.get_rgbd_contour_output_port().Eval(context)).all()
