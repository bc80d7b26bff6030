import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.sensors import CameraInfo

from systems.camera_model import PinholeCamera, look_at
from systems.contour_sampling import (
    closed_contour_samples,
    order_closed_contour,
    polygon_centroid,
    resample_polyline,
    signed_area,
)
from systems.contour_sensor import (
    ContourModel,
    ProjectedContourSensor,
    planar_outline_model,
    project_contour,
    rectangle_vertices,
)
from systems.image_stage import ExtractionStatus

K = 50


def top_down_camera():
    return PinholeCamera.from_fov(640, 480, 60.0, look_at([0, 0, 1.0], [0, 0, 0]))


def test_pinhole_projection_and_look_at_conventions():
    camera = top_down_camera()
    assert camera.fx == pytest.approx(320.0 / np.tan(np.radians(30.0)))
    uv = camera.project(np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]))
    np.testing.assert_allclose(uv[0], [319.5, 239.5])
    assert uv[1, 0] > 319.5 and uv[1, 1] == pytest.approx(239.5)  # world +x -> image right
    assert uv[2, 1] < 239.5 and uv[2, 0] == pytest.approx(319.5)  # world +y -> image up
    np.testing.assert_allclose(uv[1, 0] - 319.5, camera.fx * 0.1)
    with pytest.raises(ValueError, match="behind the camera"):
        camera.project(np.array([[0, 0, 2.0]]))
    with pytest.raises(ValueError, match="parallel"):
        look_at([0, 0, 1], [0, 0, 0], up=[0, 0, 1])
    info = camera.camera_info()
    assert (info.width(), info.height()) == (640, 480)
    # Drake measures from the image corner: the centred camera's principal point is the
    # exact image centre there, and half a pixel less in ours (pixel centres at integers).
    assert (info.center_x(), info.center_y()) == pytest.approx((320.0, 240.0))
    assert CameraInfo(640, 480, 1.0).center_x() == pytest.approx(319.5)  # Drake's own


@pytest.mark.parametrize("closed", [True, False])
def test_algorithm_2_resamples_to_exactly_k_uniform_points(closed):
    polyline = np.array([[0, 0], [3, 0], [3, 0], [3, 4], [0, 4]], dtype=float)  # a repeat
    points = resample_polyline(polyline, 14, closed)
    assert points.shape == (14, 2)
    length = 14.0 if closed else 10.0
    spacing = length / (14 if closed else 13)
    path = np.vstack([points, points[:1]]) if closed else points
    chords = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert np.all(chords <= spacing + 1e-9)  # chords cut corners, never longer
    np.testing.assert_allclose(np.sort(chords)[-6:], spacing)
    np.testing.assert_allclose(points[0], polyline[0])
    if not closed:
        np.testing.assert_allclose(points[-1], polyline[-1])


def test_algorithm_2_degenerate_polylines_are_clear_errors():
    with pytest.raises(ValueError, match="zero length"):
        resample_polyline(np.ones((5, 2)), 10, closed=False)
    with pytest.raises(ValueError, match="at least 2 points"):
        resample_polyline(np.ones((1, 2)), 10, closed=True)
    with pytest.raises(ValueError, match="NaN"):
        resample_polyline(np.array([[0, 0], [np.nan, 1]]), 10, closed=False)
    np.testing.assert_allclose(resample_polyline(np.array([[0, 0], [2, 0]]), 3, False),
                               [[0, 0], [1, 0], [2, 0]])


def test_closed_ordering_is_clockwise_on_screen_from_the_grasp_centroid_ray():
    square = np.array([[0, 0], [0, 10], [20, 10], [20, 0]], dtype=float)  # either winding
    ordered = order_closed_contour(square, grasp_point=[2.0, 5.0])
    np.testing.assert_allclose(ordered[0], [20.0, 5.0])  # far side of the ray
    assert signed_area(ordered) > 0  # clockwise with v down
    np.testing.assert_allclose(polygon_centroid(square), [10, 5])
    # Grasped at the other end: the first sample follows the grasp.
    other = closed_contour_samples(square, [18.0, 5.0], 12).reshape(-1, 2)
    np.testing.assert_allclose(other[0], [0.0, 5.0])
    with pytest.raises(ValueError, match="no area"):
        order_closed_contour(np.array([[0, 0], [1, 1], [2, 2]]), [0, 0])


def test_sensor_projects_and_samples_each_body():
    camera = top_down_camera()
    vertices = rectangle_vertices(0.3, 0.1)
    model = planar_outline_model(1, vertices, 0.01, np.array([-0.12, 0.0]), K)
    sensor = ProjectedContourSensor(camera, model)
    context = sensor.CreateDefaultContext()
    X_WB = RigidTransform(RollPitchYaw(0, 0, 0.3), [0.05, -0.02, 0.0])
    sensor.get_body_poses_input_port().FixValue(context, [RigidTransform(), X_WB])
    contour = sensor.get_contour_output_port().Eval(context)
    corners = camera.project(np.column_stack([vertices, np.full(4, 0.01)])
                             @ X_WB.rotation().matrix().T + X_WB.translation())
    grasp = camera.project(X_WB.multiply([-0.12, 0.0, 0.01]))[0]
    np.testing.assert_allclose(contour, closed_contour_samples(corners, grasp, K))
    np.testing.assert_allclose(sensor.get_grasp_point_output_port().Eval(context), grasp)
    # The first sample is the far end of the plate (top-down camera: a similarity).
    far_end = camera.project(X_WB.multiply([0.15, 0.0, 0.01]))[0]
    np.testing.assert_allclose(contour[:2], far_end, atol=1e-9)
    # An open two-body polyline uses each point's own body.
    two = ContourModel(np.array([0, 1]), np.zeros((2, 3)), False, 3)
    ends = camera.project(np.vstack([np.zeros(3), X_WB.translation()]))
    np.testing.assert_allclose(project_contour(camera, two, [RigidTransform(), X_WB]),
                               np.vstack([ends[0], ends.mean(axis=0), ends[1]]).ravel())
    with pytest.raises(ValueError, match="one body index per point"):
        ContourModel(np.array([0]), np.zeros((2, 3)), False, 3)
    with pytest.raises(ValueError, match="grasp point"):
        ContourModel(np.zeros(3, int), np.zeros((3, 3)), True, 3)


def test_the_projected_sensor_does_not_see_the_samples_outside_the_image():
    """A camera delivers nothing of the part of an object out of view: the station's
    projected contour is NaN there and only there (the paper's servo holds on any NaN,
    ``servo.occlusion: complete`` completes them), the ground truth stays."""
    from diagrams.scenario import load_scenario
    from diagrams.station import OpenLoop, make_station

    scenario = load_scenario("box")
    scenario.workspace.upper[0] = 1.0
    loop = OpenLoop(make_station(scenario))
    assert np.all(np.isfinite(loop.read("contour")))
    loop.move_to(scenario.initial_pose_array() + [0.6, 0.0, 0.0], 0.2)  # out to the right
    assert loop.read("contour_status")[0] == ExtractionStatus.CONTOUR_REJECTED
    truth = loop.read("true_contour").reshape(-1, 2)
    outside = (truth[:, 0] > scenario.camera.width - 0.5) | (truth[:, 0] < -0.5) | \
        (truth[:, 1] > scenario.camera.height - 0.5) | (truth[:, 1] < -0.5)
    assert 0 < outside.sum() < len(truth)
    contour = loop.read("contour").reshape(-1, 2)
    np.testing.assert_array_equal(np.isnan(contour[:, 0]), outside)
    np.testing.assert_array_equal(contour[~outside], truth[~outside])


def test_the_harmonic_start_is_the_papers_on_a_circle_and_smooth_on_an_l():
    from systems.contour_sampling import closed_contour_samples

    t = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    circle = np.column_stack([300 + 50 * np.cos(t), 200 + 50 * np.sin(t)])
    grasp = np.array([280.0, 190.0])
    np.testing.assert_allclose(closed_contour_samples(circle, grasp, K, "harmonic"),
                               closed_contour_samples(circle, grasp, K, "ray"), atol=1e-3)
    # An L whose ray grasp -> centroid sweeps past its inner corner as the grasp moves:
    # the paper's start jumps (by ~60 px however fine the grasp's steps), the harmonic
    # start moves continuously (its steps halve with the grasp's).
    L = np.array([[0, 0], [200, 0], [200, 60], [60, 60], [60, 160], [0, 160]], float) + 100

    def largest_step(rule, count):
        firsts = np.array([closed_contour_samples(L, [gx, 140.0], K, rule)[:2]
                           for gx in np.linspace(100, 300, count)])
        return np.linalg.norm(np.diff(firsts, axis=0), axis=1).max()

    assert largest_step("ray", 321) > 50.0 and largest_step("ray", 81) > 50.0
    assert largest_step("harmonic", 321) < 0.35 * largest_step("harmonic", 81)
    # Attached to the object: rotating the outline and the grasp rotates the contour.
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s], [s, c]])
    turned = closed_contour_samples(L @ R.T, np.array([125.0, 125.0]) @ R.T, K, "harmonic")
    np.testing.assert_allclose(turned.reshape(-1, 2),
                               closed_contour_samples(L, [125.0, 125.0], K, "harmonic")
                               .reshape(-1, 2) @ R.T, atol=0.05)
    with pytest.raises(ValueError, match="start rule"):
        closed_contour_samples(L, [125.0, 125.0], K, "corner")
