"""A real arm through Drake's LCM iiwa interface: the hardware station, proven against a
simulated arm behind the same channels (memq:// LCM, in-process)."""


import numpy as np
import pytest
from pydrake.lcm import DrakeLcmParams

from diagrams.hardware import Lcm, make_simulated_arm, shared_lcm
from diagrams.overrides import Override
from diagrams.run import run
from diagrams.scenario import load_scenario
from diagrams.station import make_station, record_contour_at
from systems.contour_sensor import KinematicPixels
from systems.gripper_pose import JointsPose


def lcm_twin(scenario, url="memq://"):
    return scenario.with_overrides([Override.set("driver=!Lcm {lcm_bus: loopback}"),
                                    Override.set(f"lcm_buses.loopback={{lcm_url: '{url}'}}")])


@pytest.mark.slow
def test_the_servo_converges_through_lcm_as_it_does_directly():
    """box_arm (LWR, rendered camera, alpha 0.1) with the arm's measured pose in the
    estimator (what a real arm reports): measured, direct 37 iterations to ASE 0.39 px,
    through LCM 45 iterations to 0.28 px."""
    direct = load_scenario("box_arm")
    direct.estimator_pose = "measured"
    direct.max_iterations = 200
    offset = np.array([0.05, 0.03, 0.2])
    target = record_contour_at(direct, direct.initial_pose_array() + offset)
    reference = run(direct, 0, offset, target_contour=target)
    hardware = lcm_twin(direct)
    arm = make_simulated_arm(hardware)
    result = run(hardware, 0, offset, target_contour=target, companions=[arm])
    assert reference["converged"] and result["converged"]
    assert result["final_ase"] < 1.0
    assert abs(result["final_ase"] - reference["final_ase"]) < 1.0
    assert result["holding_iterations"] == 1  # the first frame: no image had arrived yet
    # The status channel closed the loop: the measured pose is where the servo ended.
    assert np.linalg.norm(np.subtract(result["final_pose"], reference["final_pose"])[:2]) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("contour, max_rotation", [("2d", 0.04), ("rgbd", 0.06)])
def test_a_spatial_servo_runs_through_lcm_as_it_does_directly(contour, max_rotation):
    """plate_6dof with the rendered camera: full 6-DoF gripper poses commanded through the
    arm's differential IK over LCM, the measured pose (forward kinematics of the reported
    joints) in the estimator; it converges as the direct run does. Measured, 2-D: direct 86
    iterations, 8.8 mm and 15 mrad from the target; through LCM 170 iterations, 12.6 mm and
    25 mrad (the rendered contour's own bias). RGB-D: the simulated arm publishes the colour
    and the (zlib-compressed) depth image in one lcmt_image_array and the station reads the
    depths at the samples as the simulated camera does: direct 43 iterations, 11.7 mm and
    48 mrad (the largest axis), depths 5.8 mm RMS off; through LCM 88 iterations, 2.6 mm and
    24 mrad, depths 1.6 mm: the rendered camera's spread, not the bus."""
    direct = load_scenario("plate_6dof", [Override.set("max_iterations=300"),
                                          Override.set(f"servo.contour={contour}")],
                           sensor="rendered")
    offset = np.array(direct.target_offset)
    target = record_contour_at(direct, direct.target_pose(offset))
    reference = run(direct, 0, offset, target_contour=target)
    hardware = lcm_twin(direct)
    result = run(hardware, 0, offset, target_contour=target,
                 companions=[make_simulated_arm(hardware)])
    assert reference["converged"] and result["converged"]
    assert len(result["final_pose"]) == 6
    assert sum(result["lcm"]["dropped"]["image"].values()) == 0  # every image usable
    for outcome in (reference, result):
        error = np.array(outcome["final_pose_error"])
        assert np.linalg.norm(error[:3]) < 0.015 and np.abs(error[3:]).max() < max_rotation
        if contour == "rgbd":
            assert outcome["final_depth_error_mm"] < 10.0


def test_the_hardware_station_has_the_simulated_stations_ports():
    hardware = make_station(lcm_twin(load_scenario("box_marker"))).diagram
    simulated = make_station(load_scenario("box_marker")).diagram
    names = {simulated.get_output_port(i).get_name() for i in range(simulated.num_output_ports())}
    assert {hardware.get_output_port(i).get_name()
            for i in range(hardware.num_output_ports())} == \
        names - {"true_contour", "object_points"} | {"robot_status_received", "lcm_dropped"}
    assert hardware.get_input_port(0).get_name() == "pose_command"
    assert shared_lcm(DrakeLcmParams(lcm_url="memq://")) is \
        shared_lcm(DrakeLcmParams(lcm_url="memq://"))


def test_an_lcm_driver_needs_an_arm_and_camera_images():
    gantry = load_scenario("box")
    gantry.driver = Lcm()
    with pytest.raises(ValueError, match="needs robot: !Arm"):
        gantry.validate()
    with pytest.raises(ValueError, match="camera images"):
        lcm_twin(load_scenario("box", robot="arm"))
    with pytest.raises(ValueError, match="target contour is given"):
        run(lcm_twin(load_scenario("box_arm")), 0, (0.01, 0.0, 0.0))


def test_kinematic_pixels_project_the_gripper_and_the_clamp():
    scenario = load_scenario("cable")
    camera = scenario.camera.make_camera()
    clamp = [0.25, -0.25, 0.008]
    system = KinematicPixels(camera, 0.008, clamp)
    context = system.CreateDefaultContext()
    system.get_gripper_pose_input_port().FixValue(context, [0.05, -0.1, 1.0])
    gripper = camera.project(np.array([[0.05, -0.1, 0.008]]))[0]
    np.testing.assert_allclose(system.get_grasp_point_output_port().Eval(context), gripper)
    np.testing.assert_allclose(system.get_end_points_output_port().Eval(context),
                               [*camera.project(np.array([clamp]))[0], *gripper])
    closed = KinematicPixels(camera, 0.008, None)
    closed_context = closed.CreateDefaultContext()
    closed.get_gripper_pose_input_port().FixValue(closed_context, [0.0, 0.0, 0.0])
    assert np.all(np.isnan(closed.get_end_points_output_port().Eval(closed_context)[:2]))


def test_joints_pose_is_the_arms_forward_kinematics():
    station = make_station(load_scenario("box", robot="lwr"))
    arm = station.robot
    pose = np.array([0.03, -0.05, 0.4])
    q = arm.solve_configuration(pose)
    system = JointsPose(arm.gravity_model(), arm.controller_gripper)
    context = system.CreateDefaultContext()
    system.get_positions_input_port().FixValue(context, q)
    np.testing.assert_allclose(system.get_pose_output_port().Eval(context), pose, atol=1e-5)


def _status(q, utime):
    from drake import lcmt_iiwa_status

    message = lcmt_iiwa_status()
    message.utime, message.num_joints = utime, len(q)
    for field in ("joint_position_measured", "joint_position_commanded", "joint_position_ipo",
                  "joint_velocity_estimated", "joint_torque_measured", "joint_torque_commanded",
                  "joint_torque_external"):
        setattr(message, field, list(q) if "position" in field else [0.0] * len(q))
    return message.encode()


def _image(width, height, data_size, pixel_format=None, utime=1):
    from drake import lcmt_image, lcmt_image_array

    image = lcmt_image()
    image.width, image.height, image.row_stride = width, height, 4 * width
    image.data = bytes(data_size)
    image.size = len(image.data)
    image.pixel_format = lcmt_image.PIXEL_FORMAT_RGBA if pixel_format is None else pixel_format
    image.channel_type = lcmt_image.CHANNEL_TYPE_UINT8
    image.compression_method = lcmt_image.COMPRESSION_METHOD_NOT_COMPRESSED
    array = lcmt_image_array()
    array.header.utime, array.num_images, array.images = utime, 1, [image]
    return array.encode()


def _image_message(*images, depths=None, row_stride=None):
    """An lcmt_image_array of ``images`` (width, height, pixel format, channel type[,
    "zlib"]): zero colour bytes, depth images of ``depths`` (m, each pixel; 1 m)."""
    import zlib as zlib_module

    from drake import lcmt_image, lcmt_image_array

    array = lcmt_image_array()
    array.num_images, array.images = len(images), []
    for width, height, pixel_format, channel_type, *zlib in images:
        image = lcmt_image()
        image.width, image.height = width, height
        image.row_stride = 4 * width if row_stride is None else row_stride
        image.data = bytes(image.row_stride * height)
        if pixel_format == lcmt_image.PIXEL_FORMAT_DEPTH:
            values = np.broadcast_to(1.0 if depths is None else depths, (height, width))
            image.data = np.ascontiguousarray(values, dtype="<f4").tobytes()
        image.compression_method = lcmt_image.COMPRESSION_METHOD_NOT_COMPRESSED
        if zlib:
            image.data = zlib_module.compress(image.data)
            image.compression_method = lcmt_image.COMPRESSION_METHOD_ZLIB
        image.size = len(image.data)
        image.pixel_format, image.channel_type = pixel_format, channel_type
        array.images.append(image)
    return array


def test_an_rgbd_camera_on_lcm_sends_a_depth_image_of_the_colour_images_size():
    from drake import lcmt_image

    from diagrams.lcm_guard import check_image

    rgba = (64, 48, lcmt_image.PIXEL_FORMAT_RGBA, lcmt_image.CHANNEL_TYPE_UINT8)
    depth = (64, 48, lcmt_image.PIXEL_FORMAT_DEPTH, lcmt_image.CHANNEL_TYPE_FLOAT32, "zlib")
    assert check_image(_image_message(rgba, depth), depth=True) is None
    assert check_image(_image_message(rgba), depth=False) is None
    assert check_image(_image_message(rgba), depth=True) == "malformed"  # no depth
    assert check_image(_image_message(rgba, (32, 48, *depth[2:])), depth=True) == "malformed"
    assert check_image(_image_message(rgba, (*depth[:3], lcmt_image.CHANNEL_TYPE_UINT16,
                                             "zlib")), depth=True) == "malformed"
    assert check_image(_image_message(rgba, depth, depth), depth=True) == "malformed"
    # Uncompressed depths are refused: Drake's decoder reads a quarter of them.
    assert check_image(_image_message(rgba, depth[:4]), depth=True) == "malformed"
    # The RGB-D station reads it: the same ports, an RGB-D contour of 3K.
    scenario = lcm_twin(load_scenario("plate_6dof", [Override.set("servo.contour=rgbd")],
                                      sensor="rendered"))
    station = make_station(scenario)
    assert station.diagram.GetOutputPort("contour").size() == 3 * scenario.servo.num_samples


def test_depth_images_that_would_crash_or_blind_the_station_are_refused():
    """A padded row stride (Drake's decoder makes a 0 x 0 image of it, and the station's
    depth sampling an IndexError), a zlib bomb (inflated only as far as the image's size,
    not to gigabytes), and depths that are NaN, infinite, negative, zero or garbage: each
    refused by reason; an image with some holes (a real camera's zeros) passes."""
    import time
    import zlib

    from drake import lcmt_image

    from diagrams.lcm_guard import check_image

    rgba = (64, 48, lcmt_image.PIXEL_FORMAT_RGBA, lcmt_image.CHANNEL_TYPE_UINT8)
    depth = (64, 48, lcmt_image.PIXEL_FORMAT_DEPTH, lcmt_image.CHANNEL_TYPE_FLOAT32, "zlib")
    assert check_image(_image_message(rgba, depth, row_stride=4 * 64 + 8), True) == "malformed"
    bomb = _image_message(rgba, depth)
    bomb.images[1].data = zlib.compress(bytes(1 << 26), 9)  # 64 kB that inflate to 64 MiB
    bomb.images[1].size = len(bomb.images[1].data)
    start = time.perf_counter()
    assert check_image(bomb, depth=True) == "malformed"
    assert time.perf_counter() - start < 0.5
    rng = np.random.default_rng(0)
    garbage = np.frombuffer(rng.bytes(4 * 64 * 48), "<f4").reshape(48, 64)
    holes = np.where(rng.random((48, 64)) < 0.2, 0.0, 1.2)
    for values, reason in ((np.nan, "not_finite"), (np.inf, "not_finite"),
                           (-1.0, "out_of_limits"), (0.0, "out_of_limits"),
                           (garbage, "out_of_limits"), (holes, None)):
        assert check_image(_image_message(rgba, depth, depths=values), True) == reason, reason


def test_bad_messages_on_the_bus_are_dropped_and_counted_never_a_crash():
    """Messages from the bus are input: a status of 6 joints, NaN positions, out of limits,
    garbage bytes on the status and the image channels, an image whose data is shorter
    than its size or of a label format, time stamps that repeat or go back: each dropped
    and counted, the station survives, no pose before the first valid status, and the
    valid status after them is taken."""
    from pydrake.systems.analysis import Simulator

    from diagrams.lcm_guard import REASONS

    scenario = lcm_twin(load_scenario("box_arm"), url="memq://guard")
    station = make_station(scenario)
    lcm = shared_lcm(DrakeLcmParams(lcm_url="memq://guard"))
    driver = scenario.driver
    q = station.robot.solve_configuration(scenario.initial_pose_array())
    bad_statuses = [_status(q[:6], 1), _status([np.nan] * 7, 2), _status(q + 10.0, 3),
                    b"\x00\x01garbage"]
    bad_images = [b"garbage bytes", _image(64, 48, 100), _image(64, 48, 64 * 48 * 4, 7)]
    context = station.create_context()
    simulator = Simulator(station.diagram, context)
    station.diagram.GetInputPort("pose_command").FixValue(context,
                                                          scenario.initial_pose_array())
    for message in bad_statuses:
        lcm.Publish(driver.status_channel, message)
    for message in bad_images:
        lcm.Publish(driver.image_channel, message)
    simulator.AdvanceTo(0.2)
    assert np.all(np.isnan(station.diagram.GetOutputPort("gripper_pose").Eval(context)))
    assert np.all(np.isnan(station.diagram.GetOutputPort("contour").Eval(context)))
    lcm.Publish(driver.status_channel, _status(q, 10))
    lcm.Publish(driver.status_channel, _status(q, 10))  # repeated: stale
    lcm.Publish(driver.status_channel, _status(q, 5))  # back in time: stale
    simulator.AdvanceTo(0.4)
    dropped = station.diagram.GetOutputPort("lcm_dropped").Eval(context).reshape(2, -1)
    counts = {channel: dict(zip(REASONS, row, strict=True))
              for channel, row in zip(("status", "image"), dropped, strict=True)}
    assert counts["status"] == {"undecodable": 1, "malformed": 1, "not_finite": 1,
                                "out_of_limits": 1, "stale": 2}
    assert counts["image"]["undecodable"] == 1 and counts["image"]["malformed"] == 2
    assert station.diagram.GetOutputPort("robot_status_received").Eval(context)[0] == 1
    np.testing.assert_allclose(station.diagram.GetOutputPort("gripper_pose").Eval(context),
                               scenario.initial_pose_array(), atol=1e-5)


def test_no_arm_on_the_bus_is_no_pose_and_says_so(tmp_path):
    """No status ever: the run ends no_robot_status, with no final pose (none made up)."""
    scenario = lcm_twin(load_scenario("box_arm"), url="memq://nobody")
    target = np.linspace(100.0, 200.0, 100)
    result = run(scenario, 0, (0.0, 0.0, 0.0), target_contour=target)
    assert result["status"] == "no_robot_status" and not result["converged"]
    assert result["final_pose"] is None and result["final_pose_error"] is None
    assert result["lcm"]["statuses_received"] == 0
