"""The end-effector marker tracker, on synthetic and rendered images."""

import cv2
import numpy as np
import pytest

from diagrams.scenario import load_scenario
from systems.appearance import MARKER_RGBA
from systems.image_stage import ExtractionStatus
from systems.marker_tracker import MarkerTracker, locate_marker
from tests.conftest import default_frame, sensed_point_errors

GREEN = tuple(int(255 * c) for c in MARKER_RGBA[:3])
TABLE = (216, 216, 204)


def image_with_discs(discs, noise=0.0, seed=0):
    image = np.zeros((480, 640, 3), np.uint8)
    image[:] = TABLE
    for (u, v), radius in discs:
        cv2.circle(image, (int(round(u * 16)), int(round(v * 16))), int(radius * 16), GREEN,
                   -1, cv2.LINE_AA, shift=4)
    if noise:
        rng = np.random.default_rng(seed)
        image = np.clip(image + rng.normal(0, noise, image.shape), 0, 255).astype(np.uint8)
    return image


def test_the_marker_centroid_is_found_to_a_fraction_of_a_pixel():
    point, status = locate_marker(image_with_discs([((250.3, 180.7), 7.0)], noise=4.0))
    assert status == ExtractionStatus.OK
    np.testing.assert_allclose(point, [250.3, 180.7], atol=0.25)


def test_a_smaller_green_distractor_is_ignored_and_no_marker_is_lost():
    point, _ = locate_marker(image_with_discs([((400.0, 300.0), 7.0), ((100.0, 50.0), 3.0)]))
    np.testing.assert_allclose(point, [400.0, 300.0], atol=0.25)
    point, status = locate_marker(image_with_discs([]))
    assert status == ExtractionStatus.OBJECT_LOST and np.all(np.isnan(point))
    _, status = locate_marker(image_with_discs([((100.0, 50.0), 1.5)]))  # a few pixels
    assert status == ExtractionStatus.OBJECT_LOST


def test_marker_tracker_system_fix_value_eval():
    from pydrake.systems.sensors import ImageRgba8U

    tracker = MarkerTracker()
    context = tracker.CreateDefaultContext()
    rgb = image_with_discs([((320.0, 240.0), 6.0)])
    image = ImageRgba8U(640, 480)
    image.mutable_data[:, :, :3] = rgb
    image.mutable_data[:, :, 3] = 255
    tracker.get_color_image_input_port().FixValue(context, image)
    np.testing.assert_allclose(tracker.get_marker_point_output_port().Eval(context),
                               [320.0, 240.0], atol=0.25)
    assert tracker.get_status_output_port().Eval(context)[0] == ExtractionStatus.OK
    with pytest.raises(ValueError, match="min_area"):
        MarkerTracker(min_area=0.0)


def marker_error(loop) -> float:
    """Pixels between the tracked marker and the projected grasp point (the cable's
    gripper end)."""
    station, context = loop.station.diagram, loop.context
    tracker = station.GetSubsystemByName("marker_tracker")
    marker = tracker.get_marker_point_output_port().Eval(tracker.GetMyContextFromRoot(context))
    sensor = station.GetSubsystemByName("contour_sensor")
    sensor_context = sensor.GetMyContextFromRoot(context)
    truth = (sensor.get_grasp_point_output_port().Eval(sensor_context)
             if loop.station.scenario.object.closed_contour else
             sensor.get_end_points_output_port().Eval(sensor_context)[2:])
    return float(np.linalg.norm(marker - truth))


@pytest.mark.parametrize("name", ["box", "cable", "box_tilted"])
def test_rendered_marker_is_the_grasp_pixel_and_drives_the_extractor(name):
    """Measured on the default frames: 0.18 px (box top-down and tilted) and 0.67 px
    (cable: the marker sits 1 mm over the cable's top) from the projected grasp point."""
    scenario = load_scenario(name, robot="gantry", sensor="rendered")
    scenario.sensor.tracking = "marker"
    loop = default_frame(scenario)
    assert marker_error(loop) < 1.0
    assert loop.read("marker_status")[0] == ExtractionStatus.OK
    error = sensed_point_errors(loop)
    assert error.mean() < 1.2 and error.max() < 2.5


def test_marker_tracking_is_refused_where_the_marker_cannot_be_seen():
    scenario = load_scenario("cable", sensor="rendered")  # the LWR
    scenario.sensor.tracking = "marker"
    with pytest.raises(ValueError, match="wrist hides the marker on a straight tool"):
        scenario.validate()
    scenario = load_scenario("box", sensor="rendered")
    scenario.sensor.tracking = "laser"
    with pytest.raises(ValueError, match="sensor tracking must be one of"):
        scenario.validate()


@pytest.mark.slow
def test_closed_loop_with_the_marker_tracker_converges(tmp_path):
    from diagrams.simulate import main

    out = tmp_path / "run"
    assert main(["--scenario", "box_tilted", "--tracking", "marker", "--seed", "0",
                 "--target-offset", "0.05", "0.03", "0.2", "--output", str(out),
                 "--quiet"]) == 0
    import json

    result = json.loads((out / "result.json").read_text())
    assert result["converged"] and result["final_ase"] < 1.0
    sensor = result["params"]["sensor"]
    assert sensor["_tag"] == "!Rendered" and sensor["tracking"] == "marker"


@pytest.mark.parametrize("name", ["cable", "box_arm"])
def test_an_l_shaped_tool_lets_the_camera_track_the_arms_marker(name):
    """The LWR with the gripper 12 cm from the flange axis: the finger crosses the
    marker disc, the tracker joins its two halves. Measured: 0.53 px (cable) and
    0.18 px (box) from the projected grasp pixel."""
    scenario = load_scenario(name, robot="lwr", sensor="rendered")
    scenario.robot.tool_reach = -0.12
    scenario.sensor.tracking = "marker"
    loop = default_frame(scenario)
    assert marker_error(loop) < 1.0
    error = sensed_point_errors(loop)
    assert error.mean() < 0.8 and error.max() < 1.5


def test_a_marker_split_by_the_finger_is_one_marker():
    image = image_with_discs([((300.0, 200.0), 7.0)])
    image[198:203, 280:320] = (240, 190, 25)  # the yellow finger (1 cm, 5 px) across it
    point, status = locate_marker(image)
    assert status == ExtractionStatus.OK
    np.testing.assert_allclose(point, [300.0, 200.0], atol=0.3)
