"""The simulated driver, ``driver: !Simulated {}``: the robot and the object are simulated
in one MultibodyPlant; the station of ``diagrams.station`` with its ports."""

from dataclasses import dataclass
from typing import ClassVar

from pydrake.geometry import Meshcat
from pydrake.systems.framework import DiagramBuilder

from diagrams.sensors import Projected
from diagrams.station import Station, export_sensor
from diagrams.visualization import add_visualization
from diagrams.world import (
    add_object_points,
    add_projected_sensor,
    add_world,
    gripper_occlusion_px,
)


@dataclass
class Simulated:
    """The robot and the object are simulated in one MultibodyPlant."""

    kind: ClassVar[str] = "simulated"

    def problems(self, robot) -> list[str]:
        del robot
        return []

    def make_station(self, scenario, meshcat: Meshcat | None, tracking: bool) -> Station:
        """The simulated station of ``scenario`` (see ``diagrams.station.make_station``)."""
        builder = DiagramBuilder()
        world = add_world(builder, scenario)
        plant, held = world.plant, world.held_object
        builder.ExportInput(world.robot.connect_pose_command(builder, plant), "pose_command")
        builder.ExportOutput(world.robot.connect_gripper_pose(builder, plant), "gripper_pose")
        camera = scenario.camera.make_camera()
        projected = add_projected_sensor(builder, plant, camera, held, scenario.contour_start)
        servo = scenario.servo
        rgbd = servo.rgbd
        ports = scenario.sensor.add_to(builder, world, scenario.camera, projected,
                                       servo.period if tracking else None,
                                       gripper_occlusion_px(scenario, camera), depth=rgbd)
        if rgbd:
            ports = scenario.sensor.add_depth(builder, world, ports, projected, servo)
        contour = export_sensor(builder, ports, scenario)
        builder.ExportOutput(projected.get_contour_output_port(), "true_contour")
        points = add_object_points(builder, plant, held.points())
        builder.ExportOutput(points.get_object_points_output_port(), "object_points")
        if meshcat is not None:
            height = scenario.object.contour_height()
            shown = contour
            if servo.pose_space.spatial and not rgbd:  # drawn where the object is, in 3-D
                shown = Projected.add_depth(builder, world, ports, projected, servo).contour
            add_visualization(builder, world, scenario.visualization, meshcat, camera,
                              shown, servo.period, height,
                              servo.depth_weight if servo.pose_space.spatial or rgbd else None)
            held.visualize(builder, plant, meshcat, scenario.servo.period)
        diagram = builder.Build()
        diagram.set_name(f"station_{scenario.name}")
        return Station(scenario, diagram, camera, world.robot, plant, held, world.fixtures)
