"""The simulated scene: plant (robot + held object) -> contour sensor -> servo.

``build_scene`` makes the whole diagram from a typed ``Scenario``. Without a
target contour it builds the open-loop scene (the pose command is an exported
input), which is how the target contour is recorded: move by the target offset,
let the object settle, record the contour, as the paper's experiments do.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.gantry import Gantry, add_gantry, connect_pose_command, set_gantry_pose
from diagrams.objects import HeldObject, add_rigid_object, rigid_object_inertia_about_grasp
from diagrams.scenario import Scenario
from diagrams.servo import make_servo_diagram
from systems.contour_sensor import ProjectedContourSensor

TABLE_COLOR = [0.85, 0.85, 0.8, 1.0]
TABLE_SIZE = (2.0, 2.0, 0.05)
OBJECT_CLEARANCE = 0.002  # m between the table top and the object's underside


@dataclass
class Scene:
    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    gantry: Gantry
    held_object: HeldObject
    sensor: ProjectedContourSensor
    servo: Diagram | None  # None for the open-loop scene

    def create_context(self, scenario: Scenario):
        """A default context with the robot at rest at the scenario's initial pose."""
        context = self.diagram.CreateDefaultContext()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        set_gantry_pose(self.plant, plant_context, self.gantry, scenario.initial_pose_array())
        return context

    def contour(self, context) -> np.ndarray:
        return self.sensor.get_contour_output_port().Eval(
            self.sensor.GetMyContextFromRoot(context))


def build_scene(scenario: Scenario, target_contour: np.ndarray | None = None,
                seed: int = 0) -> Scene:
    """Build the scene diagram for ``scenario``.

    With ``target_contour`` the servo subdiagram closes the loop (exported outputs
    ``pose_command``, ``status``, ``ase``, ``feature``, ``local_target``); without,
    the diagram exports the input ``pose_command`` for open-loop use.
    """
    scenario.validate()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=scenario.time_step,
                             discrete_contact_approximation="sap"), builder)
    plant.RegisterVisualGeometry(
        plant.world_body(), RigidTransform([0, 0, -0.5 * TABLE_SIZE[2]]), Box(*TABLE_SIZE),
        "table_visual", np.array(TABLE_COLOR))
    obj = scenario.object
    height = OBJECT_CLEARANCE + 0.5 * obj.thickness
    # The gantry's PD gains are tuned for the held object.
    gantry = add_gantry(plant, scenario.gantry, height, obj.mass,
                        rigid_object_inertia_about_grasp(obj))
    held = add_rigid_object(plant, obj, gantry.gripper, scenario.servo.num_samples)
    plant.Finalize()

    sensor = builder.AddNamedSystem(
        "contour_sensor", ProjectedContourSensor(scenario.camera.make_camera(),
                                                 held.contour_model))
    builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
    pose_input = connect_pose_command(builder, plant, gantry)

    servo = None
    if target_contour is None:
        builder.ExportInput(pose_input, "pose_command")
    else:
        target_contour = np.asarray(target_contour, dtype=float)
        expected = 2 * scenario.servo.num_samples
        if target_contour.shape != (expected,) or not np.all(np.isfinite(target_contour)):
            raise ValueError(f"target contour must be {expected} finite pixel coordinates")
        servo = builder.AddNamedSystem("servo", make_servo_diagram(
            scenario.servo, scenario.object_length, scenario.initial_pose_array(), seed))
        target = builder.AddNamedSystem("target_contour", ConstantVectorSource(target_contour))
        builder.Connect(sensor.get_contour_output_port(), servo.GetInputPort("contour"))
        builder.Connect(target.get_output_port(), servo.GetInputPort("target_contour"))
        builder.Connect(servo.GetOutputPort("pose_command"), pose_input)
        for name in ("pose_command", "status", "ase", "feature", "local_target"):
            builder.ExportOutput(servo.GetOutputPort(name), name)
    builder.ExportOutput(sensor.get_contour_output_port(), "contour")
    diagram = builder.Build()
    diagram.set_name(f"scene_{scenario.name}")
    return Scene(diagram, plant, scene_graph, gantry, held, sensor, servo)


def record_contour_at(scenario: Scenario, pose: np.ndarray) -> np.ndarray:
    """Command the robot to ``pose`` from the initial pose, let the object settle for
    ``scenario.settle_time`` and return the contour the sensor sees."""
    scene = build_scene(scenario)
    context = scene.create_context(scenario)
    scene.diagram.GetInputPort("pose_command").FixValue(context, np.asarray(pose, float))
    simulator = Simulator(scene.diagram, context)
    simulator.AdvanceTo(scenario.settle_time)
    return scene.contour(simulator.get_context()).copy()
