"""Closed-contour extraction on synthetic and rendered images."""

import cv2
import numpy as np
import pytest

from diagrams.scenario import load_scenario
from systems.contour_extractor import (
    ContourExtractor,
    ExtractionStatus,
    OpenContourExtractor,
    extract_closed_contour,
    extract_open_contour,
)
from systems.contour_sampling import closed_contour_samples
from tests.conftest import default_frame, sensed_point_errors

K = 50
BLUE = (25, 75, 230)
TABLE = (216, 216, 204)


def synthetic_image(corners, size=(480, 640), extra=None):
    image = np.zeros((*size, 3), np.uint8)
    image[:] = TABLE
    cv2.fillPoly(image, [np.round(corners * 16).astype(np.int32)], BLUE, lineType=cv2.LINE_AA,
                 shift=4)
    if extra is not None:
        extra(image)
    return image


CORNERS = np.array([[200.0, 200.0], [420.0, 200.0], [420.0, 270.0], [200.0, 270.0]])
GRASP = np.array([215.0, 235.0])


def truth():
    # The edge of a filled pixel-grid polygon lies half a pixel outside the vertex
    # centres fillPoly draws through (pixels 200..420 are blue: edges at 199.5, 420.5).
    return closed_contour_samples(CORNERS + [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5],
                                             [-0.5, 0.5]], GRASP, K)


def point_errors(contour):
    return np.linalg.norm((contour - truth()).reshape(-1, 2), axis=1)


def test_clean_image_gives_the_exact_ordered_contour():
    contour, status = extract_closed_contour(synthetic_image(CORNERS), GRASP, K)
    assert status == ExtractionStatus.OK
    assert point_errors(contour).max() < 0.6
    np.testing.assert_allclose(contour[:2], [420.5, 235.0], atol=0.6)  # far end first


def test_noise_and_blur_keep_the_contour_within_a_pixel():
    rng = np.random.default_rng(0)

    def noisy(image):
        image[:] = np.clip(image + rng.normal(0, 12, image.shape), 0, 255).astype(np.uint8)

    blurred = cv2.GaussianBlur(synthetic_image(CORNERS, extra=noisy), (5, 5), 1.2)
    contour, status = extract_closed_contour(blurred, GRASP, K)
    assert status == ExtractionStatus.OK
    assert point_errors(contour).mean() < 1.0


def test_a_smaller_distractor_blob_is_ignored():
    def distractor(image):
        cv2.circle(image, (560, 80), 25, BLUE, -1)

    contour, status = extract_closed_contour(synthetic_image(CORNERS, extra=distractor),
                                             GRASP, K)
    assert status == ExtractionStatus.OK and point_errors(contour).max() < 0.6


def test_partial_exit_and_loss_are_reported_not_guessed():
    leaving = CORNERS + [300.0, 0.0]  # the right end is outside the 640 px wide image
    contour, status = extract_closed_contour(synthetic_image(leaving), GRASP + 300.0, K)
    assert status == ExtractionStatus.CONTOUR_REJECTED and np.all(np.isnan(contour))
    empty = np.full((480, 640, 3), TABLE, np.uint8)
    contour, status = extract_closed_contour(empty, GRASP, K)
    assert status == ExtractionStatus.OBJECT_LOST and np.all(np.isnan(contour))


def rendered_point_errors(scenario):
    """Per-point pixel errors of the extracted contour against the projection in the
    scenario's default frame (whose extraction must succeed)."""
    loop = default_frame(scenario)
    assert loop.read("contour_status")[0] == ExtractionStatus.OK
    return sensed_point_errors(loop)


def test_rendered_box_matches_the_projected_ground_truth():
    """Drake RenderEngineVtk, top-down camera: measured mean 0.38 px, max 1.3 px over a
    moving sequence (see the issue note); here one frame."""
    scenario = load_scenario("box", sensor="rendered")
    error = rendered_point_errors(scenario)
    assert error.mean() < 0.6 and error.max() < 1.5


def test_extractor_system_fix_value_eval():
    from pydrake.systems.sensors import ImageRgba8U

    system = ContourExtractor(K)
    context = system.CreateDefaultContext()
    rgb = synthetic_image(CORNERS)
    image = ImageRgba8U(640, 480)
    image.mutable_data[:, :, :3] = rgb
    image.mutable_data[:, :, 3] = 255
    system.get_color_image_input_port().FixValue(context, image)
    system.get_grasp_point_input_port().FixValue(context, GRASP)
    assert system.get_status_output_port().Eval(context)[0] == ExtractionStatus.OK
    assert point_errors(system.get_contour_output_port().Eval(context)).max() < 0.6


CABLE = np.array([[100, 300], [200, 250], [300, 240], [400, 260], [500, 320]], np.int32)
ENDS = np.array([100.0, 300.0, 500.0, 320.0])


def cable_image(extra=None, thickness=8):
    image = np.full((480, 640, 3), TABLE, np.uint8)
    cv2.polylines(image, [CABLE], False, (30, 30, 30), thickness)
    if extra is not None:
        extra(image)
    return image


def cable_truth():
    from systems.contour_sampling import resample_polyline
    return resample_polyline(CABLE.astype(float), K, closed=False)


def test_open_contour_is_the_centre_line_from_the_first_end():
    contour, status, roi = extract_open_contour(cable_image(), ENDS, K)
    assert status == ExtractionStatus.OK
    error = np.linalg.norm(contour.reshape(-1, 2) - cable_truth(), axis=1)
    # The round caps of the drawn line lie ~half its width beyond the ends.
    assert np.median(error) < 1.0 and error.max() < 5.0
    assert np.linalg.norm(contour[:2] - ENDS[:2]) < 5.0  # first sample at the first end
    assert roi.dtype == np.uint8 and roi[300, 100] == 255 and roi[50, 50] == 0
    # Swapping the known ends reverses the contour.
    reverse, _, _ = extract_open_contour(cable_image(), ENDS[[2, 3, 0, 1]], K)
    np.testing.assert_allclose(reverse.reshape(-1, 2)[::-1], contour.reshape(-1, 2), atol=1.0)


def test_open_contour_ignores_what_is_outside_the_region_of_interest():
    def distractor(image):
        cv2.circle(image, (560, 80), 30, (20, 20, 20), -1)  # a larger dark blob

    _, _, roi = extract_open_contour(cable_image(), ENDS, K)
    contour, status, _ = extract_open_contour(cable_image(distractor), ENDS, K, roi=roi)
    assert status == ExtractionStatus.OK
    assert np.median(np.linalg.norm(contour.reshape(-1, 2) - cable_truth(), axis=1)) < 1.0


def test_open_contour_leaving_the_image_or_lost_is_reported():
    def off_edge(image):
        cv2.line(image, (500, 320), (639, 400), (30, 30, 30), 8)

    _, status, _ = extract_open_contour(cable_image(off_edge), ENDS, K)
    assert status == ExtractionStatus.CONTOUR_REJECTED
    _, status, _ = extract_open_contour(np.full((480, 640, 3), TABLE, np.uint8), ENDS, K)
    assert status == ExtractionStatus.OBJECT_LOST


def test_open_extractor_keeps_its_region_of_interest_in_the_context():
    from pydrake.systems.sensors import ImageRgba8U

    system = OpenContourExtractor(K)
    context = system.CreateDefaultContext()
    image = ImageRgba8U(640, 480)
    image.mutable_data[:, :, :3] = cable_image()
    image.mutable_data[:, :, 3] = 255
    system.get_color_image_input_port().FixValue(context, image)
    system.get_end_points_input_port().FixValue(context, ENDS)
    assert system.region_of_interest(context) is None
    clone = context.Clone()
    simulator_roi = _apply_unrestricted_update(system, context)
    assert simulator_roi is not None and simulator_roi[300, 100] == 255
    assert system.region_of_interest(clone) is None  # clones are independent
    assert system.get_status_output_port().Eval(context)[0] == ExtractionStatus.OK


def _apply_unrestricted_update(system, context):
    from pydrake.systems.analysis import Simulator
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.01)  # the periodic update at t = 0 runs
    return system.region_of_interest(simulator.get_context())


def test_rendered_cable_matches_the_projected_ground_truth():
    """Measured over 10 random gantry poses: mean 0.91 px, max 2.0 px (top-down camera)."""
    scenario = load_scenario("cable", robot="gantry", sensor="rendered")
    error = rendered_point_errors(scenario)
    assert error.mean() < 1.5 and error.max() < 2.5


@pytest.mark.parametrize("name", ["cable", "box_arm"])
def test_the_arm_in_view_does_not_leak_into_the_extracted_contour(name):
    """The LWR between the camera and the object (default scenes). Before the arm was
    saturated orange and lit by a point light at the camera, its shaded wrist merged
    with the dark cable (25 px mean error) and it hid the box's grasped end; measured
    over 10 random poses now: cable 0.40 / 3.97 px (mean / max), box_arm 0.47 / 1.81."""
    scenario = load_scenario(name, robot="lwr", sensor="rendered")
    error = rendered_point_errors(scenario)
    assert error.mean() < 0.8 and error.max() < 2.5


def test_an_object_that_outgrew_its_region_of_interest_is_searched_everywhere():
    _, _, roi = extract_open_contour(cable_image(), ENDS, K, roi_dilation=3)
    moved = CABLE + [0, 40]  # farther than the ROI margin in one frame

    def shifted(image):
        image[:] = TABLE
        cv2.polylines(image, [moved], False, (30, 30, 30), 8)

    ends = ENDS + [0, 40, 0, 40]
    contour, status, _ = extract_open_contour(cable_image(shifted), ends, K, roi=roi)
    assert status == ExtractionStatus.OK
    assert abs(np.mean(contour[1::2]) - (np.mean(cable_truth()[:, 1]) + 40)) < 1.0
