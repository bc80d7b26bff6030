"""Closed-contour extraction on synthetic and rendered images."""

import cv2
import numpy as np
import pytest

from diagrams.scenario import load_scenario
from diagrams.scene import build_scene
from systems.contour_extractor import (
    ContourExtractor,
    ExtractionStatus,
    extract_closed_contour,
)
from systems.contour_sampling import closed_contour_samples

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


def test_rendered_box_matches_the_projected_ground_truth():
    """Drake RenderEngineVtk, top-down camera: measured mean 0.38 px, max 1.3 px over a
    moving sequence (see the issue note); here one frame."""
    scenario = load_scenario("box", sensor="rendered")
    scene = build_scene(scenario)
    context = scene.create_context()
    assert scene.diagram.GetOutputPort("extraction_status").Eval(context)[0] == \
        ExtractionStatus.OK
    error = np.linalg.norm((scene.contour(context) - scene.true_contour(context))
                           .reshape(-1, 2), axis=1)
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
    with pytest.raises(ValueError, match="closed contours only"):
        load_scenario("cable", sensor="rendered")
