"""The simulated world: one MultibodyPlant with the table, the robot, the held object
and the fixtures (a contact arm), and its exact contour projection.

Both simulated drivers build on it: the simulated station (``diagrams.simulated``) and
the simulated arm behind an LCM interface (``diagrams.hardware.make_simulated_arm``).
"""

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from diagrams.objects import HeldObject
from diagrams.rendering import no_lcm_buses
from systems.appearance import TABLE_RGBA
from systems.camera_model import PinholeCamera
from systems.contour_sensor import ProjectedContourSensor
from systems.object_points import ObjectPoints, ShapePoints

TABLE_SIZE = (2.0, 2.0, 0.05)


@dataclass
class World:
    """What ``add_world`` put in a builder."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    robot: object  # GantryRobot | KukaArm: gripper_frame, initialize, connect_* methods
    held_object: HeldObject
    fixtures: tuple  # the rest of the world that sets itself up (a contact arm)
    lcm_buses: object  # the builder's LcmBuses: the null bus of what publishes nothing
    occluder: object = None  # the scenario's systems.occluder.Occluder (None: none)


def add_world(builder: DiagramBuilder, scenario) -> World:
    """The scenario's plant (its ``plant`` config) with the table, the robot, the held
    object and the fixtures; the plant finalized and the object's own systems connected."""
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    plant.RegisterVisualGeometry(
        plant.world_body(), RigidTransform([0, 0, -0.5 * TABLE_SIZE[2]]), Box(*TABLE_SIZE),
        "table_visual", TABLE_RGBA)
    held_kind = scenario.object
    height = held_kind.rest_height()
    marker_height = held_kind.contour_height() - height + 0.001
    robot = scenario.robot.add_to(plant, height, *held_kind.payload(), marker_height,
                                  scenario.servo.pose_space)
    held = held_kind.add_to(plant, robot.gripper_frame, scenario.servo.num_samples,
                            scenario.initial_pose_array())
    fixtures = () if scenario.contact_arm is None else (scenario.contact_arm.add_to(plant),)
    plant.Finalize()
    held.connect(builder, plant)
    occluder = None if scenario.occluder is None else scenario.occluder.add_to(builder,
                                                                            scene_graph)
    return World(plant, scene_graph, robot, held, fixtures, no_lcm_buses(builder), occluder)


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


def add_object_points(builder: DiagramBuilder, plant: MultibodyPlant, shape: ShapePoints,
                      name: str = "object_points") -> ObjectPoints:
    """Points of the held object in the world (its shape points: the true shape; its
    outline's: a depth), wired to the plant."""
    points = builder.AddNamedSystem(name, ObjectPoints(shape))
    if points.get_body_poses_input_port() is not None:
        builder.Connect(plant.get_body_poses_output_port(), points.get_body_poses_input_port())
    else:
        builder.Connect(plant.get_deformable_body_configuration_output_port(),
                        points.get_deformable_configuration_input_port())
    return points


def gripper_occlusion_px(scenario, camera: PinholeCamera) -> float:
    """The robot's occlusion radius around the grasp point, in pixels at the start."""
    pose = scenario.initial_pose_array()
    grasp = pose[:3] if scenario.servo.pose_space.spatial else \
        np.array([pose[0], pose[1], scenario.object.contour_height()])
    depth = float(np.linalg.norm(grasp - camera.X_WC.translation()))
    return camera.fx * scenario.robot.occlusion_radius / depth
