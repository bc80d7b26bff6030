"""The station: robot + held object + camera, one diagram with the same ports in
simulation and on a real arm (the shape of ``manipulation``'s ``MakeHardwareStation``).

    pose_command (x, y, theta) --> [station] --> contour (2K), contour_status,
                                                 gripper_pose (measured x, y, theta),
                                                 color_image (rendered sensor, real camera),
                                                 true_contour (simulation: the exact projection),
                                                 object_points (simulation: the true shape),
                                                 marker_status (marker tracking)

``make_station(scenario)`` asks the scenario's driver kind to build it, the way robot,
object and sensor kinds add themselves: ``!Simulated`` (``diagrams.simulated``: the
world of ``diagrams.world`` in one plant) or ``!Lcm`` (``diagrams.hardware``: a real
arm and camera over LCM). Either way it is a ``Station``: a diagram, its camera, and
how to start it (``initialize``, ``create_context(seed)``). A closed loop is the station
plus the servo subdiagram (``diagrams.run``); ``OpenLoop`` moves the station alone
(targets, experiments that move and settle).
"""

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import Adder, Gain, RandomSource

from systems.camera_model import PinholeCamera
from systems.image_stage import ExtractionStatus
from systems.pose_space import SPATIAL


@dataclass
class Station:
    """A station diagram (simulated or a real arm's) and the handles that start it."""

    scenario: object  # the diagrams.scenario.Scenario it was built from
    diagram: Diagram
    camera: PinholeCamera
    robot: object  # GantryRobot | KukaArm: initialize(plant, root_context, pose)
    plant: object | None = None  # the MultibodyPlant (None: a real arm)
    held_object: object | None = None  # the simulated object (None: a real one)
    fixtures: tuple = ()  # the rest of the world that sets itself up (a contact arm)

    def initialize(self, root_context) -> None:
        """Robot at rest at the scenario's initial pose (a real arm: its controllers
        start there), the object as it starts (a cable on its initial arc), fixtures in
        place, in ``root_context`` (a context of any diagram that contains this one)."""
        self.robot.initialize(self.plant, root_context, self.scenario.initial_pose_array())
        parts = self.fixtures if self.held_object is None else (self.held_object,
                                                                *self.fixtures)
        for part in parts:
            part.initialize(self.plant, root_context)

    def create_context(self, seed: int = 0):
        """A context at the start (``initialize``), its random sources (the contour
        noise) seeded by ``seed``."""
        return seeded_context(self.diagram, seed, (self,))


def seeded_context(diagram: Diagram, seed: int, parts):
    """A default context of ``diagram`` with its random sources seeded by ``seed`` (the
    same seed, the same noise, whatever ran before in the process: Drake's default
    seeds count the random sources built so far) and each of ``parts`` initialized."""
    context = diagram.CreateDefaultContext()
    diagram.SetRandomContext(context, RandomGenerator(seed))
    for part in parts:
        part.initialize(context)
    return context


def make_station(scenario, meshcat: Meshcat | None = None, tracking: bool = True) -> Station:
    """The station diagram for ``scenario`` (a loaded, validated ``Scenario``), built by
    its driver kind. With ``meshcat`` the scene and the contour the sensor sees are drawn
    there. ``tracking`` False: the vision keeps no per-frame state (no region of interest
    from the previous frame, no periodic event), so nothing is rendered until an output
    is read (targets)."""
    return scenario.driver.make_station(scenario, meshcat, tracking)


def export_sensor(builder: DiagramBuilder, ports, scenario) -> OutputPort:
    """Export a sensor's ports (``diagrams.sensors.SensorPorts``) as the station's:
    ``contour`` (with the scenario's contour noise), ``contour_status`` and the extras;
    returns the contour port."""
    contour = ports.contour
    if scenario.contour_noise_px > 0:
        contour = _add_contour_noise(builder, contour, scenario.contour_noise_px,
                                     scenario.servo.period)
    builder.ExportOutput(contour, "contour")
    builder.ExportOutput(ports.status, "contour_status")
    for name, port in ports.extra.items():
        builder.ExportOutput(port, name)
    return contour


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


class Recorded(NamedTuple):
    """What a target recording saw: the contour, the object's shape points in the world
    (m; None where the station cannot know them: a real arm) and its outline in the image
    (N x 2 px; None unless the sensor tells occlusions and saw it whole: what fills the
    run's hidden stretches, ``OccludedContourExtractor.set_target_outline``)."""

    contour: np.ndarray
    object_points: np.ndarray | None
    outline: np.ndarray | None = None


def target_pose_problem(scenario, pose) -> str | None:
    """Why the robot cannot be sent to ``pose`` to record a target (None: it can): outside
    the workspace or the held object's reach, or the held object in the table."""
    pose = np.asarray(pose, dtype=float)
    if not scenario.workspace_contains(pose):
        space = scenario.servo_workspace()
        reach = "" if not np.isfinite(getattr(space, "reach_radius", np.inf)) else (
            f" or beyond {space.reach_radius:.3f} m of {np.round(space.reach_center, 4).tolist()}"
            " (the held object's reach)")
        return (f"target pose {np.round(pose, 4).tolist()} is outside the workspace box "
                f"{scenario.workspace.lower} .. {scenario.workspace.upper}{reach}")
    problem = scenario.table_problem(pose)
    if problem:
        return (f"target pose {np.round(SPATIAL.readable(pose), 4).tolist()} (x, y, z, roll, "
                f"pitch, yaw) {problem}")
    return None


def record_contour_at(scenario, pose, seed: int = 0) -> np.ndarray:
    """The contour ``record_target`` records at ``pose``."""
    return record_target(scenario, pose, seed).contour


def record_target(scenario, pose, seed: int = 0) -> Recorded:
    """Command the robot to ``pose`` from the initial pose, let the object settle for
    ``scenario.settle_time`` and return the contour the sensor sees (with the scenario's
    contour noise, seeded by ``seed``) and the object's points there."""
    pose = np.asarray(pose, dtype=float)
    problem = target_pose_problem(scenario, pose)
    if problem:
        raise ValueError(problem)
    # No frame tracking while it settles: nothing is rendered until the one look.
    # The target as the camera saw it before the run: no occluder in the way.
    unoccluded = dataclasses.replace(scenario, occluder=None)
    loop = OpenLoop(make_station(unoccluded, tracking=False), seed)
    loop.move_to(pose, scenario.settle_time)
    contour = loop.read("contour")
    if not np.all(np.isfinite(contour)):
        status = ExtractionStatus(int(loop.read("contour_status")[0]))
        raise ValueError(
            f"the camera cannot see the object's contour at the target pose "
            f"{np.round(pose, 4).tolist()} ({status.name.lower()}): it is occluded or "
            "leaves the image; move the camera or choose another target")
    diagram = loop.station.diagram
    outline = loop.read("object_outline") if diagram.HasOutputPort("object_outline") else None
    return Recorded(contour, loop.read("object_points") if diagram.HasOutputPort(
        "object_points") else None, outline if outline is not None and len(outline) else None)
