"""The station: robot + held object + camera, one diagram with the same ports in
simulation and on a real arm (the shape of ``manipulation``'s ``MakeHardwareStation``).

    pose_command (x, y, theta) --> [station] --> contour (2K), contour_status,
                                                 gripper_pose (measured x, y, theta),
                                                 color_image (rendered sensor, real camera),
                                                 true_contour (simulation: the exact projection),
                                                 marker_status (marker tracking)

``make_station(scenario)`` builds it from the scenario's kinds: the robot
(``!Gantry`` / ``!Arm``), the object (``!Box`` / ``!LPlate`` / ``!Cable``), the
sensor (``!Projected`` / ``!Rendered``) and the driver (``!Simulated``, or ``!Lcm``:
``diagrams.hardware``); each kind adds itself. A closed loop is the station plus
the servo subdiagram (``diagrams.run``); ``OpenLoop`` moves the station alone
(targets, experiments that move and settle).
"""

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.geometry import Box, Meshcat, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import Adder, Gain, RandomSource

from diagrams.objects import HeldObject
from diagrams.scenario import Scenario
from diagrams.visualization import add_visualization
from systems.appearance import TABLE_RGBA
from systems.camera_model import PinholeCamera
from systems.contour_sensor import ProjectedContourSensor
from systems.image_stage import ExtractionStatus

TABLE_SIZE = (2.0, 2.0, 0.05)


@dataclass
class Station:
    """The station diagram and the handles that set up its contexts."""

    scenario: Scenario
    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    robot: object  # GantryRobot | LwrArm: gripper_frame, initialize, connect_* methods
    held_object: HeldObject
    camera: PinholeCamera
    fixtures: tuple = ()  # the rest of the world that sets itself up (a contact arm)

    def initialize(self, root_context) -> None:
        """Robot at rest at the scenario's initial pose, the object as it starts (a
        cable on its initial arc), fixtures in place, in ``root_context`` (a context of
        any diagram that contains this station)."""
        self.robot.initialize(self.plant, root_context, self.scenario.initial_pose_array())
        for part in (self.held_object, *self.fixtures):
            part.initialize(self.plant, root_context)

    def create_context(self, seed: int = 0):
        """A context at the start (``initialize``), its random sources (the contour
        noise) seeded by ``seed``: the same seed, the same noise, whatever ran before
        in the process (Drake's default seeds count the random sources built so far)."""
        context = self.diagram.CreateDefaultContext()
        self.diagram.SetRandomContext(context, RandomGenerator(seed))
        self.initialize(context)
        return context


def make_station(scenario: Scenario, meshcat: Meshcat | None = None,
                 tracking: bool = True) -> Station:
    """The station diagram for ``scenario`` (validated here). With ``meshcat`` the
    scene and the contour the sensor sees are drawn there. ``tracking`` False: the
    vision keeps no per-frame state (no region of interest from the previous frame, no
    periodic event), so nothing is rendered until an output is read (targets)."""
    scenario.validate()
    if scenario.driver.kind != "simulated":
        from diagrams.hardware import make_hardware_station  # it builds on this module

        return make_hardware_station(scenario, meshcat)
    builder = DiagramBuilder()
    plant, scene_graph, robot, held, fixtures = add_world(builder, scenario)
    thing = scenario.object
    builder.ExportInput(robot.connect_pose_command(builder, plant), "pose_command")
    builder.ExportOutput(robot.connect_gripper_pose(builder, plant), "gripper_pose")
    camera = scenario.camera.make_camera()
    contour_port = export_sensor(builder, scenario, scene_graph, camera, held, plant,
                                 tracking)
    if meshcat is not None:
        add_visualization(builder, scene_graph, meshcat, camera, contour_port,
                          scenario.servo.period, thing.contour_height())
        held.visualize(builder, plant, meshcat, scenario.servo.period)
    diagram = builder.Build()
    diagram.set_name(f"station_{scenario.name}")
    return Station(scenario, diagram, plant, scene_graph, robot, held, camera, fixtures)


def add_world(builder: DiagramBuilder, scenario: Scenario):
    """The simulated world: one MultibodyPlant (the scenario's ``plant`` config) with the
    table, the robot, the held object and the fixtures (a contact arm); returns (plant,
    scene_graph, robot, held object, fixtures), the plant finalized and the object's own
    systems connected."""
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    plant.RegisterVisualGeometry(
        plant.world_body(), RigidTransform([0, 0, -0.5 * TABLE_SIZE[2]]), Box(*TABLE_SIZE),
        "table_visual", TABLE_RGBA)
    thing = scenario.object
    height = thing.rest_height()
    marker_height = thing.contour_height() - height + 0.001
    robot = scenario.robot.add_to(plant, height, *thing.payload(), marker_height)
    held = thing.add_to(plant, robot.gripper_frame, scenario.servo.num_samples,
                        scenario.initial_pose_array())
    fixtures = () if scenario.contact_arm is None else (scenario.contact_arm.add_to(plant),)
    plant.Finalize()
    held.connect(builder, plant)
    return plant, scene_graph, robot, held, fixtures


def add_projected_sensor(builder: DiagramBuilder, plant: MultibodyPlant,
                         camera: PinholeCamera, held: HeldObject,
                         start_rule: str) -> ProjectedContourSensor:
    """The exact projection of the held object's outline, wired to the plant; closed
    contours start by ``start_rule``."""
    projected = builder.AddNamedSystem("contour_sensor", ProjectedContourSensor(
        camera, dataclasses.replace(held.contour_model, start_rule=start_rule)))
    builder.Connect(plant.get_body_poses_output_port(), projected.get_body_poses_input_port())
    if projected.get_deformable_configuration_input_port() is not None:
        builder.Connect(plant.get_deformable_body_configuration_output_port(),
                        projected.get_deformable_configuration_input_port())
    return projected


def export_sensor(builder: DiagramBuilder, scenario: Scenario, scene_graph: SceneGraph,
                  camera: PinholeCamera, held: HeldObject, plant: MultibodyPlant,
                  tracking: bool = True) -> OutputPort:
    """The exact projection (``true_contour``) and the scenario's sensor (``contour``,
    ``contour_status`` and its extras), with the scenario's contour noise; returns the
    contour port. ``tracking``: see ``make_station``."""
    projected = add_projected_sensor(builder, plant, camera, held, scenario.contour_start)
    ports = scenario.sensor.add_to(builder, scene_graph, camera, projected,
                                   scenario.servo.period if tracking else None,
                                   gripper_occlusion_px(scenario, camera))
    contour = ports.contour
    if scenario.contour_noise_px > 0:
        contour = _add_contour_noise(builder, contour, scenario.contour_noise_px,
                                     scenario.servo.period)
    builder.ExportOutput(contour, "contour")
    builder.ExportOutput(ports.status, "contour_status")
    builder.ExportOutput(projected.get_contour_output_port(), "true_contour")
    for name, port in ports.extra.items():
        builder.ExportOutput(port, name)
    return contour


def gripper_occlusion_px(scenario: Scenario, camera: PinholeCamera) -> float:
    """The robot's occlusion radius around the grasp point, in pixels at the start."""
    x, y, _ = scenario.initial_pose_array()
    grasp = np.array([x, y, scenario.object.contour_height()])
    depth = float(np.linalg.norm(grasp - camera.X_WC.translation()))
    return camera.fx * scenario.robot.occlusion_radius / depth


def _add_contour_noise(builder: DiagramBuilder, contour_port, sigma: float, period: float):
    """contour + N(0, sigma^2) per coordinate, a new draw every servo period (seeded
    through the root context's random generator)."""
    size = contour_port.size()
    noise = builder.AddNamedSystem("contour_noise", RandomSource(
        RandomDistribution.kGaussian, size, period))
    gain = builder.AddNamedSystem("contour_noise_gain", Gain(sigma, size))
    adder = builder.AddNamedSystem("noisy_contour", Adder(2, size))
    builder.Connect(noise.get_output_port(), gain.get_input_port())
    builder.Connect(contour_port, adder.get_input_port(0))
    builder.Connect(gain.get_output_port(), adder.get_input_port(1))
    return adder.get_output_port()


class OpenLoop:
    """The station alone under fixed pose commands: move, let the object settle, read
    its outputs (targets, and the experiments that move the object and look)."""

    def __init__(self, station: Station, seed: int = 0):
        """``seed``: of the station's random sources (``Station.create_context``)."""
        self.station = station
        self.simulator = Simulator(station.diagram, station.create_context(seed))
        self._command = station.diagram.GetInputPort("pose_command")
        self.pose = station.scenario.initial_pose_array()
        self._command.FixValue(self.context, self.pose)

    @property
    def context(self):
        return self.simulator.get_context()

    def move_to(self, pose, settle: float, ramp_steps: int = 1) -> None:
        """Command ``pose`` and wait ``settle`` seconds. With ``ramp_steps`` > 1 the
        robot goes there through that many equally spaced commands, ``settle`` / 2
        apart in total, first (large motions stay quasi-static)."""
        pose = np.asarray(pose, dtype=float)
        for fraction in np.linspace(0.0, 1.0, ramp_steps + 1)[1:-1]:
            self._hold(self.pose + fraction * (pose - self.pose), 0.5 * settle / ramp_steps)
        self._hold(pose, settle)
        self.pose = pose

    def _hold(self, pose: np.ndarray, duration: float) -> None:
        self._command.FixValue(self.context, pose)
        self.simulator.AdvanceTo(self.context.get_time() + duration)

    def read(self, name: str) -> np.ndarray:
        """The station's output ``name`` now (a copy)."""
        return np.array(self.station.diagram.GetOutputPort(name).Eval(self.context), copy=True)


def record_contour_at(scenario: Scenario, pose, seed: int = 0) -> np.ndarray:
    """Command the robot to ``pose`` from the initial pose, let the object settle for
    ``scenario.settle_time`` and return the contour the sensor sees (with the scenario's
    contour noise, seeded by ``seed``)."""
    pose = np.asarray(pose, dtype=float)
    if not scenario.workspace_contains(pose):
        space = scenario.servo_workspace()
        reach = "" if not np.isfinite(space.reach_radius) else (
            f" or beyond {space.reach_radius:.3f} m of {np.round(space.reach_center, 4).tolist()}"
            " (the held object's reach)")
        raise ValueError(f"target pose {np.round(pose, 4).tolist()} is outside the workspace "
                         f"box {scenario.workspace.lower} .. {scenario.workspace.upper}{reach}")
    # No frame tracking while it settles: nothing is rendered until the one look.
    loop = OpenLoop(make_station(scenario, tracking=False), seed)
    loop.move_to(pose, scenario.settle_time)
    contour = loop.read("contour")
    if not np.all(np.isfinite(contour)):
        status = ExtractionStatus(int(loop.read("contour_status")[0]))
        raise ValueError(
            f"the camera cannot see the object's contour at the target pose "
            f"{np.round(pose, 4).tolist()} ({status.name.lower()}): it is occluded or "
            "leaves the image; move the camera or choose another target")
    return contour
