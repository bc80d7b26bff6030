"""A real KUKA arm through Drake's LCM iiwa interface (``driver: !Lcm {...}``).

The hardware station has the same ports as the simulated one (input
``pose_command``; outputs ``contour``, ``contour_status``, ``gripper_pose``,
``color_image``, and ``marker_status`` with marker tracking) and the same
differential IK::

    pose_command --> [diff IK on the arm model] --q--> IiwaCommandSender --> IIWA_COMMAND
    IIWA_STATUS --> IiwaStatusReceiver --q_measured--> [forward kinematics] --> gripper_pose
    camera images (lcmt_image_array) --> LcmImageArrayToImages --> [contour extractor]
                                                                    --> contour

With an RGB-D contour (``servo.contour: rgbd``) the same message carries the camera's
depth image (``PIXEL_FORMAT_DEPTH``, 32-bit float metres, the colour image's size), read at
each sample as for the simulated camera (``ImageContourDepth``), zlib-compressed (Drake's
decoder reads only a quarter of an uncompressed 32-bit image); a message without it, or
with it uncompressed, is dropped (``malformed``).

``make_simulated_arm`` is the other side for tests and dry runs: the simulated world
(arm + object + rendered camera) commanded by joint positions over LCM, publishing the
arm's status and the camera's images, as Drake's iiwa driver and a camera process do.
Both sides of an in-process test share one ``DrakeLcm`` per URL (``shared_lcm``), so
``memq://`` connects them.

The arm must be at the scenario's initial pose when the station starts: differential
IK starts from that configuration (the measured joints only feed ``gripper_pose``).
"""

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status, lcmt_image_array
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm, DrakeLcmParams
from pydrake.manipulation import (
    IiwaCommandReceiver,
    IiwaCommandSender,
    IiwaControlMode,
    IiwaStatusReceiver,
    IiwaStatusSender,
    kIiwaLcmStatusPeriod,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, Multiplexer
from pydrake.systems.sensors import ImageToLcmImageArrayT, LcmImageArrayToImages, PixelType

from diagrams.kuka_arm import KukaArm
from diagrams.lcm_guard import REASONS, LcmMessageGuard, ReadyGate, check_image, check_status
from diagrams.rendering import add_rendered_camera
from diagrams.sensors import add_image_depth
from diagrams.station import Station, export_sensor
from diagrams.visualization import add_contour_visualizer
from diagrams.world import add_projected_sensor, add_world, gripper_occlusion_px
from systems.contour_sensor import KinematicPixels
from systems.gripper_pose import JointsPose

#: How long before the servo's sampling instant a camera frame is taken and sent
#: (transport latency); the servo then samples the newest frame.
IMAGE_LEAD = 0.002  # s

_BUSES: dict[tuple[str, str], DrakeLcm] = {}
#: The LCM providers (lcm_url schemes) LCM has.
LCM_SCHEMES = ("udpm", "memq", "tcpq", "file")


@dataclass
class Lcm:
    """A real arm over LCM: joint position commands on ``command_channel``
    (``lcmt_iiwa_command``, from the same differential IK as in simulation) and the
    measured joints on ``status_channel`` (``lcmt_iiwa_status``), as Drake's
    ``manipulation/kuka_iiwa`` driver speaks them; camera images on
    ``image_channel`` (``lcmt_image_array``, e.g. from Drake's ``ImageToLcmImageArrayT``
    or any camera process that publishes them), all on the scenario's LCM bus
    ``lcm_bus`` (``lcm_buses:`` in the scenario, Drake's ``DrakeLcmParams``)."""

    kind: ClassVar[str] = "lcm"
    lcm_bus: str = "default"
    command_channel: str = "IIWA_COMMAND"
    status_channel: str = "IIWA_STATUS"
    image_channel: str = "DRAKE_RGBD_CAMERA_IMAGES"
    command_period: float = 0.005  # s between command messages (the driver's 200 Hz)
    # s the servo waits for the arm's first valid status (the run then ends
    # no_robot_status, with no pose: none is made up)
    status_timeout: float = 2.0

    def problems(self, robot) -> list[str]:
        problems = []
        if getattr(robot, "kind", None) != "arm":
            problems.append("driver !Lcm commands a KUKA arm: it needs robot: !Arm {...}")
        if not all((self.lcm_bus, self.command_channel, self.status_channel,
                    self.image_channel)):
            problems.append("driver !Lcm needs an lcm_bus and the three channel names")
        if not 0 < self.command_period <= 1:
            problems.append("driver command_period must be in (0, 1] s")
        if not 0 < self.status_timeout <= 600:
            problems.append("driver status_timeout must be in (0, 600] s")
        return problems

    def make_station(self, scenario, meshcat: Meshcat | None, tracking: bool) -> Station:
        """The LCM station of ``scenario``: its vision always tracks frames."""
        del tracking
        return make_lcm_station(scenario, meshcat)


def lcm_bus_problems(buses: dict, name: str) -> list[str]:
    """What is wrong with the LCM bus ``name`` of ``buses`` (a scenario's ``lcm_buses``)
    for a driver that talks on it."""
    if buses.get(name) is None:
        return [f"driver !Lcm talks on lcm_bus {name!r}: give it an lcm_url in lcm_buses "
                f"(it is {'null' if name in buses else 'missing'})"]
    url = buses[name].lcm_url
    if url and url.partition("://")[0] not in LCM_SCHEMES:
        return [f"lcm_buses {name}: lcm_url {url!r} is not an LCM URL (one of "
                f"{', '.join(scheme + '://...' for scheme in LCM_SCHEMES)})"]
    return []


def shared_lcm(params: DrakeLcmParams) -> DrakeLcm:
    """One DrakeLcm per URL and channel suffix in this process (``memq://`` is
    in-process: both ends of a loopback must publish and subscribe on the same one)."""
    key = (params.lcm_url, params.channel_suffix)
    if key not in _BUSES:
        _BUSES[key] = DrakeLcm(params)
    return _BUSES[key]


def make_lcm_station(scenario, meshcat: Meshcat | None = None) -> Station:
    """The station of ``scenario`` (``driver: !Lcm``, ``robot: !Arm``, ``sensor:
    !Rendered``: the images come from a camera on LCM)."""
    driver, held_kind = scenario.driver, scenario.object
    lcm = shared_lcm(scenario.lcm_buses[driver.lcm_bus])
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    space = scenario.servo.pose_space
    arm = KukaArm(scenario.robot, None, None, None, held_kind.rest_height(), space)
    pose_input, joint_positions = arm.add_differential_ik(builder)
    builder.ExportInput(pose_input, "pose_command")
    sender = builder.AddNamedSystem("iiwa_command_sender", IiwaCommandSender(
        7, IiwaControlMode.kPositionOnly))
    builder.Connect(joint_positions, sender.get_position_input_port())
    command = builder.AddNamedSystem("iiwa_command_publisher", LcmPublisherSystem.Make(
        driver.command_channel, lcmt_iiwa_command, lcm, publish_period=driver.command_period,
        use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(), command.get_input_port())

    # Every message checked before Drake's receivers see it (diagrams.lcm_guard).
    model = arm.gravity_model()
    lower, upper = model.GetPositionLowerLimits(), model.GetPositionUpperLimits()
    status = builder.AddNamedSystem("iiwa_status_guard", LcmMessageGuard(
        lcm, driver.status_channel, lcmt_iiwa_status,
        lambda message: check_status(message, 7, lower, upper)))
    receiver = builder.AddNamedSystem("iiwa_status_receiver", IiwaStatusReceiver(7))
    builder.Connect(status.get_message_output_port(), receiver.get_input_port())
    kinematics = builder.AddNamedSystem("gripper_pose_kinematics", JointsPose(
        model, arm.controller_gripper, space))
    builder.Connect(receiver.get_position_measured_output_port(),
                    kinematics.get_positions_input_port())
    # No pose, and no contour, before the arm's first valid status: nothing made up.
    pose = _gated(builder, "gripper_pose", kinematics.get_pose_output_port(),
                  status.get_received_output_port())
    builder.ExportOutput(pose, "gripper_pose")
    builder.ExportOutput(status.get_received_output_port(), "robot_status_received")

    rgbd = scenario.servo.rgbd
    images = builder.AddNamedSystem("image_guard", LcmMessageGuard(
        lcm, driver.image_channel, lcmt_image_array,
        lambda message: check_image(message, depth=rgbd)))
    decoder = builder.AddNamedSystem("image_decoder", LcmImageArrayToImages())
    builder.Connect(images.get_message_output_port(), decoder.image_array_t_input_port())
    dropped = builder.AddNamedSystem("lcm_dropped", Multiplexer([len(REASONS)] * 2))
    builder.Connect(status.get_dropped_output_port(), dropped.get_input_port(0))
    builder.Connect(images.get_dropped_output_port(), dropped.get_input_port(1))
    builder.ExportOutput(dropped.get_output_port(), "lcm_dropped")
    camera = scenario.camera.make_camera()
    # The ideal tracker, from the measured pose and the calibrated camera; the clamp of
    # an open contour is where it was installed.
    height = held_kind.contour_height() if held_kind.closed_contour else held_kind.rest_height()
    clamp = None if held_kind.closed_contour else [*held_kind.left_tip[:2], height]
    if space.spatial:  # the contour plane's offset from the gripper point, along its z
        height -= held_kind.rest_height()
    pixels = builder.AddNamedSystem("known_pixels", KinematicPixels(camera, height, clamp,
                                                                    space))
    builder.Connect(kinematics.get_pose_output_port(), pixels.get_gripper_pose_input_port())
    ports = scenario.sensor.add_extraction(
        builder, decoder.color_image_output_port(), pixels.get_grasp_point_output_port(),
        pixels.get_end_points_output_port(), held_kind.closed_contour,
        scenario.servo.num_samples, scenario.servo.period, gripper_occlusion_px(scenario, camera),
        scenario.contour_start)
    if rgbd:  # the depth image in the same message: the RGB-D contour, as simulated
        ports.extra["depth_image"] = decoder.depth_image_output_port()
        ports = add_image_depth(builder, ports, held_kind.closed_contour, scenario.servo,
                                scenario.sensor.depth)
    ports = dataclasses.replace(ports, contour=_gated(
        builder, "contour_until_ready", ports.contour, status.get_received_output_port()))
    contour = export_sensor(builder, ports, scenario)
    if meshcat is not None:
        add_contour_visualizer(builder, meshcat, camera, contour, scenario.servo.period,
                               held_kind.contour_height(),
                               scenario.servo.depth_weight if rgbd else None)
    diagram = builder.Build()
    diagram.set_name(f"hardware_station_{scenario.name}")
    return Station(scenario, diagram, camera, arm)


def _gated(builder: DiagramBuilder, name: str, value, ready):
    """``value`` through a ``ReadyGate`` opened by ``ready``; returns its output."""
    gate = builder.AddNamedSystem(name, ReadyGate(value.size()))
    builder.Connect(value, gate.get_input_port(0))
    builder.Connect(ready, gate.get_input_port(1))
    return gate.get_output_port()


def make_simulated_arm(scenario) -> Station:
    """The scenario's world (arm, object, rendered camera) as a real cell would be seen
    from the station: it takes ``lcmt_iiwa_command`` joint positions, publishes
    ``lcmt_iiwa_status`` every 5 ms and the camera's images (``lcmt_image_array``) every
    servo period, ``IMAGE_LEAD`` before the servo samples. Its LCM traffic is handled by
    the station's ``LcmInterfaceSystem``: simulate both in one diagram (``run(...,
    companions=[arm])``). Exports ``true_contour`` (the exact projection) for checks."""
    driver = scenario.driver
    lcm = shared_lcm(scenario.lcm_buses[driver.lcm_bus])
    builder = DiagramBuilder()
    world = add_world(builder, scenario)
    plant, robot = world.plant, world.robot
    joint_command = robot.connect_joint_command(builder, plant)
    commands = builder.AddNamedSystem("iiwa_command_subscriber", LcmSubscriberSystem.Make(
        driver.command_channel, lcmt_iiwa_command, lcm, use_cpp_serializer=True))
    receiver = builder.AddNamedSystem("iiwa_command_receiver", IiwaCommandReceiver(
        7, IiwaControlMode.kPositionOnly))
    state = builder.AddNamedSystem("arm_state", Demultiplexer([7, 7]))
    builder.Connect(plant.get_state_output_port(robot.model_instance), state.get_input_port())
    builder.Connect(commands.get_output_port(), receiver.get_message_input_port())
    builder.Connect(state.get_output_port(0), receiver.get_position_measured_input_port())
    builder.Connect(receiver.get_commanded_position_output_port(), joint_command)

    sender = builder.AddNamedSystem("iiwa_status_sender", IiwaStatusSender(7))
    zeros = builder.AddNamedSystem("zero_torques", ConstantVectorSource(np.zeros(7)))
    builder.Connect(receiver.get_commanded_position_output_port(),
                    sender.get_position_commanded_input_port())
    builder.Connect(state.get_output_port(0), sender.get_position_measured_input_port())
    builder.Connect(state.get_output_port(1), sender.get_velocity_estimated_input_port())
    builder.Connect(zeros.get_output_port(), sender.get_torque_commanded_input_port())
    builder.Connect(zeros.get_output_port(), sender.get_torque_measured_input_port())
    builder.Connect(zeros.get_output_port(), sender.get_torque_external_input_port())
    status = builder.AddNamedSystem("iiwa_status_publisher", LcmPublisherSystem.Make(
        driver.status_channel, lcmt_iiwa_status, lcm, publish_period=kIiwaLcmStatusPeriod,
        use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(), status.get_input_port())

    camera = scenario.camera.make_camera()
    depth = scenario.servo.rgbd
    rgbd = add_rendered_camera(builder, scenario.camera, plant, world.scene_graph,
                               world.lcm_buses, depth=depth)
    # zlib with a depth image: Drake's LcmImageArrayToImages (1.51) decodes only the first
    # quarter of an uncompressed 32-bit one (width x height bytes), so the station refuses
    # those (diagrams.lcm_guard.check_image).
    encoder = builder.AddNamedSystem("image_encoder", ImageToLcmImageArrayT(do_compress=depth))
    color = encoder.DeclareImageInputPort[PixelType.kRgba8U]("color")
    builder.Connect(rgbd.color_image_output_port(), color)
    if depth:  # an RGB-D camera: its depth image (m) in the same message
        builder.Connect(rgbd.depth_image_32F_output_port(),
                        encoder.DeclareImageInputPort[PixelType.kDepth32F]("depth"))
    period = scenario.servo.period
    images = builder.AddNamedSystem("image_publisher", LcmPublisherSystem.Make(
        driver.image_channel, lcmt_image_array, lcm, publish_period=period,
        publish_offset=period - IMAGE_LEAD, use_cpp_serializer=True))
    builder.Connect(encoder.image_array_t_msg_output_port(), images.get_input_port())
    projected = add_projected_sensor(builder, plant, camera, world.held_object,
                                     scenario.contour_start)
    builder.ExportOutput(projected.get_contour_output_port(), "true_contour")
    diagram = builder.Build()
    diagram.set_name(f"simulated_arm_{scenario.name}")
    return Station(scenario, diagram, camera, robot, plant, world.held_object, world.fixtures)
