"""The sponge: its generated mesh, its FEM physics against linear elasticity, the table
and the grasp, its contour, and its bad input."""

import json

import numpy as np
import pytest
from pydrake.geometry import AddContactMaterial, Box, ProximityProperties
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from diagrams.overrides import Override
from diagrams.scenario import load_scenario
from diagrams.simulate import main
from diagrams.sponge import Sponge
from diagrams.sponge_mesh import (
    box_tetrahedra,
    check_mesh,
    read_vtk,
    tetrahedron_volumes,
    top_outline,
    write_vtk,
)
from diagrams.station import OpenLoop, make_station


def test_the_generated_mesh_fills_the_box_with_positive_tetrahedra(tmp_path):
    vertices, tets = box_tetrahedra([0.12, 0.08, 0.03], [6, 4, 2])
    assert len(vertices) == 7 * 5 * 3 and len(tets) == 6 * 6 * 4 * 2
    volumes = tetrahedron_volumes(vertices, tets)
    assert np.all(volumes > 0)
    assert volumes.sum() == pytest.approx(0.12 * 0.08 * 0.03, rel=1e-12)
    outline = top_outline(vertices, tets)
    assert len(outline) == 2 * (6 + 4)  # the rim of the top face, every vertex once
    assert np.allclose(vertices[outline, 2], 0.015)
    write_vtk(tmp_path / "m.vtk", vertices, tets)
    again, tets_again = read_vtk(tmp_path / "m.vtk")
    np.testing.assert_allclose(again, vertices)
    np.testing.assert_array_equal(tets_again, tets)
    inverted = tets.copy()
    inverted[0] = inverted[0][[0, 2, 1, 3]]
    with pytest.raises(ValueError, match="1 of 288 tetrahedra are inverted"):
        check_mesh(vertices, inverted)


def _settle(diagram, plant, body, seconds):
    simulator = Simulator(diagram)
    simulator.AdvanceTo(seconds)
    positions = plant.deformable_model().GetPositions(
        plant.GetMyContextFromRoot(simulator.get_context()), body)
    return np.asarray(positions).reshape(3, -1).T if np.ndim(positions) == 1 else \
        np.asarray(positions).T


@pytest.mark.slow
def test_uniaxial_compression_strain_is_stress_over_youngs_modulus():
    """A frictionless rigid plate of mass m on top of the sponge, which stands on a
    frictionless table: uniaxial stress sigma = m g / A (the sides are free), so the
    strain is sigma / E in linear elasticity (linear elements are exact for a uniform
    strain). Measured: strain 0.0488 for sigma / E = 0.0500 with the corotated model
    (-2.4 %: its finite-strain response; the sponge's own weight adds +0.5 %), 0.0498
    with the linear one."""
    sponge = Sponge(cells=[3, 2, 2], material="corotated")
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=2e-3, discrete_contact_approximation="sap"), builder)
    frictionless = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(0.0, 0.0), properties=frictionless)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0, 0, -0.025]),
                                    Box(1.0, 1.0, 0.05), "table", frictionless)
    sponge.friction = 0.0
    H, area = sponge.thickness, sponge.length * sponge.width
    body = sponge.register(plant, RigidTransform([0, 0, 0.5 * H + 1e-4]))
    stress = 0.05 * sponge.youngs_modulus
    mass = stress * area / 9.81
    plate = plant.AddRigidBody("plate", SpatialInertia.SolidBoxWithMass(mass, 0.2, 0.2, 0.01))
    plant.RegisterCollisionGeometry(plate, RigidTransform(), Box(0.2, 0.2, 0.01), "plate",
                                    frictionless)
    joint = plant.AddJoint(PrismaticJoint("lift", plant.world_frame(), plate.body_frame(),
                                          [0, 0, 1]))
    joint.set_default_translation(H + 0.005 + 2e-4)
    plant.Finalize()
    vertices = _settle(builder.Build(), plant, body, 1.5)
    reference, _ = sponge.mesh()
    top, bottom = reference[:, 2] > 0.49 * H, reference[:, 2] < -0.49 * H
    strain = 1.0 - (vertices[top, 2].mean() - vertices[bottom, 2].mean()) / H
    assert strain == pytest.approx(stress / sponge.youngs_modulus, rel=0.05)


def cantilever_tip_sag(cells) -> float:
    """The free end's sag (m) of the sponge, its end face clamped, in the air under its
    own weight."""
    sponge = Sponge(cells=list(cells), material="linear")
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=2e-3, discrete_contact_approximation="sap"), builder)
    X_WS = RigidTransform([0.0, 0.0, 0.5])
    body = sponge.register(plant, X_WS)
    clamp = Box(0.002, 1.0, 1.0)  # the vertices of the end face x = -L/2
    plant.mutable_deformable_model().AddFixedConstraint(
        body, plant.world_body(), X_WS, clamp, X_WS.multiply(RigidTransform([-0.06, 0, 0])))
    plant.Finalize()
    vertices = _settle(builder.Build(), plant, body, 1.0)
    tip = np.isclose(vertices[:, 0], 0.06, atol=1e-3)
    return float(0.5 - vertices[tip, 2].mean())


def timoshenko_sag(sponge: Sponge, length: float) -> float:
    """Sag of a cantilever under its own weight: q L^4 / (8 E I) + q L^2 / (2 k G A)."""
    E, G = sponge.youngs_modulus, sponge.youngs_modulus / (2 * (1 + sponge.poissons_ratio))
    area, inertia = sponge.width * sponge.thickness, sponge.width * sponge.thickness ** 3 / 12
    q = sponge.mass_density * 9.81 * area
    return q * length**4 / (8 * E * inertia) + q * length**2 / (2 * (5 / 6) * G * area)


@pytest.mark.slow
def test_a_cantilevered_sponge_sags_as_a_beam_and_converges_with_the_mesh():
    """Length L = 12 cm, end face clamped, under its weight; Timoshenko's beam: 6.0 mm
    (a plate of this width is ~10 % stiffer). Linear tetrahedra are stiff in bending and
    converge from below; measured (linear FEM): 1.57 mm with 4 x 1 x 1 cells, 3.09 with
    8 x 2 x 2, 4.03 with 12 x 3 x 3, 4.57 with 16 x 4 x 4, 4.73 with 24 x 6 x 4."""
    sags = [cantilever_tip_sag(cells) for cells in ([4, 1, 1], [8, 2, 2], [12, 3, 3])]
    assert sags[0] < sags[1] < sags[2] < timoshenko_sag(Sponge(), 0.12)
    assert abs(sags[2] - sags[1]) < abs(sags[1] - sags[0])


@pytest.mark.slow
def test_the_finest_cantilever_mesh_is_within_a_fifth_of_the_beam():
    finer, finest = (cantilever_tip_sag(cells) for cells in ([16, 4, 4], [24, 6, 4]))
    assert finer < finest == pytest.approx(timoshenko_sag(Sponge(), 0.12), rel=0.25)


def sponge_vertices(loop) -> np.ndarray:
    station = loop.station
    sensor = station.diagram.GetSubsystemByName("contour_sensor")
    configuration = sensor.get_deformable_configuration_input_port().Eval(
        sensor.GetMyContextFromRoot(loop.context))
    return np.asarray(configuration.value(station.held_object.contour_model.deformable_id)
                      ).reshape(-1, 3)


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_the_sponge_rests_on_the_table_and_follows_the_gripper():
    """The station of the `sponge` scenario: the sponge lies on the table (at most 1 mm
    into it), its held vertices stay with the gripper under servo-sized and larger
    motions, and its top outline is the contour (in the image, moving with the gripper)."""
    scenario = load_scenario("sponge")
    loop = OpenLoop(make_station(scenario))
    vertices, _ = scenario.object.mesh()
    grasp = np.abs(vertices[:, 0] - scenario.object.grasp_point[0]) <= 0.01 + 1e-9
    initial = loop.read("contour")
    assert loop.read("contour_status")[0] == 0
    r0 = scenario.initial_pose_array()
    for offset in ([0.0, 0.0, 0.0], [0.02, 0.015, 0.2], [-0.02, -0.01, -0.25]):
        pose = r0 + np.asarray(offset)
        loop.move_to(pose, 0.4)
        world = sponge_vertices(loop)
        assert world[:, 2].min() > -1e-3  # no more than 1 mm into the table
        # The held vertices: where the gripper's rigid motion takes them (within 1 mm).
        c, s = np.cos(pose[2]), np.sin(pose[2])
        local = vertices[grasp, :2] - scenario.object.grasp_point
        expected = local @ np.array([[c, s], [-s, c]]) + pose[:2]
        assert np.abs(world[grasp, :2] - expected).max() < 1e-3
    moved = loop.read("contour").reshape(-1, 2)
    assert np.abs(moved - initial.reshape(-1, 2)).max() > 10.0  # the outline deformed


@pytest.mark.parametrize("yaml, message", [
    ("object: !Sponge {youngs_modulus: -1.0}", "youngs_modulus"),
    ("object: !Sponge {poissons_ratio: 0.5}", "poissons_ratio must be in (0, 0.499]"),
    ("object: !Sponge {mesh_file: /no/such/sponge.vtk}", "mesh file"),
    ("object: !Sponge {grasp_point: [0.3, 0.0]}", "captures no mesh vertex"),
    ("object: !Sponge {cells: [0, 4, 2]}", "cells"),
])
def test_bad_sponges_are_one_line_errors(tmp_path, capsys, yaml, message):
    path = tmp_path / "bad.yaml"
    path.write_text(f"base: sponge\n{yaml}\n")
    with pytest.raises(SystemExit) as exit_info:
        main(["--scenario", str(path), "--output", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_an_inverted_mesh_file_is_refused(tmp_path):
    vertices, tets = box_tetrahedra([0.12, 0.08, 0.03], [2, 2, 1])
    tets[3] = tets[3][[1, 0, 2, 3]]
    write_vtk(tmp_path / "bad.vtk", vertices, tets)
    scenario = load_scenario("sponge")
    scenario.object.mesh_file = str(tmp_path / "bad.vtk")
    with pytest.raises(ValueError, match="inverted"):
        scenario.validate()
    (tmp_path / "junk.vtk").write_text("not a mesh")
    scenario.object.mesh_file = str(tmp_path / "junk.vtk")
    with pytest.raises(ValueError, match="not an ASCII VTK"):
        scenario.validate()
    assert json.dumps(scenario.object.cells)  # the scenario itself stays serializable


def test_the_rendered_sponge_is_extracted_like_the_projected_outline():
    """The FEM sponge rendered by RenderEngineVtk (blue, on the table) and extracted by
    the closed-contour pipeline, against the projection of its top-face rim. Measured at
    rest: 0.69 px mean, 3.7 px max: from 0.4 m the camera also sees the 3 cm sides of the
    sponge off the optical axis, which the top-face ground truth leaves out."""
    from tests.conftest import default_frame, sensed_point_errors

    loop = default_frame(load_scenario("sponge", sensor="rendered"))
    assert loop.read("contour_status")[0] == 0
    error = sensed_point_errors(loop)
    assert error.mean() < 1.0 and error.max() < 4.5


@pytest.mark.slow  # 3.5 s: the default suite keeps its minute (the notebook shapes it too)
def test_the_servo_shapes_the_sponge_unchanged():
    """The servo of the other objects, parameters unchanged, on the clamped sponge (its
    default mesh, 4 x 3 x 1 cells): the ASE falls at every servo iteration until it is
    below 0.1 px (measured: converged after 24 iterations at 0.026 px)."""
    from diagrams.run import run

    scenario = load_scenario("sponge", [Override.set("max_iterations=40")])
    result = run(scenario, 0, (0.02, 0.015, 0.2))
    ase = np.asarray(result["ase"])
    assert ase[0] > 1.0 and result["holding_iterations"] == 0
    assert result["converged"] and result["final_ase"] < 0.1
    servo = ase[scenario.servo.window_size + 2:result["iterations"]]
    assert np.all(np.diff(servo[servo > 0.1]) < 0)  # every servo iteration brings it closer


@pytest.mark.slow
def test_move_and_shape_scenarios_carry_their_targets_and_press_into_the_contact(tmp_path):
    """Each move-and-shape file carries its target offset (the script's default); the
    target contour differs from the free-space one where the sponge meets the post."""
    from diagrams.station import record_contour_at

    for name, offset in (("move_and_shape_1", [0.045, 0.0, 0.0]),
                         ("move_and_shape_2", [0.04, -0.01, 0.15])):
        scenario = load_scenario(name)
        assert scenario.target_offset == offset and scenario.object.clamp_point == []
        assert scenario.contact_arm is not None
        target_pose = scenario.initial_pose_array() + offset
        pressed = record_contour_at(scenario, target_pose)
        scenario.contact_arm = None
        free = record_contour_at(scenario, target_pose)
        assert np.linalg.norm((pressed - free).reshape(-1, 2), axis=1).max() > 5.0
    path = tmp_path / "mas.yaml"
    path.write_text("base: move_and_shape_1\nmax_iterations: 8\n")
    assert main(["--scenario", str(path), "--quiet", "--output", str(tmp_path / "out")]) == 0
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["target_offset"] == [0.045, 0.0, 0.0]


def test_meshcat_draws_the_deforming_sponge():
    from pydrake.geometry import Meshcat, MeshcatParams

    meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    scenario = load_scenario("sponge")
    loop = OpenLoop(make_station(scenario, meshcat))
    loop.move_to(scenario.initial_pose_array() + [0.01, 0.0, 0.0], 0.1)
    assert meshcat.HasPath("/drake/deformable/sponge")
    assert meshcat.HasPath("/drake/contours/current/0")
