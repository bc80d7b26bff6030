import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.sensors import CameraInfo

from systems.camera_model import PinholeCamera, look_at
from systems.contour_sensor import (
    ContourModel,
    ProjectedContourSensor,
    planar_outline_model,
    polygon_area_centroid,
    project_contour,
    rectangle_vertices,
    sample_closed_outline,
)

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
    # Same principal point convention as Drake's own field-of-view constructor.
    drake_info = CameraInfo(640, 480, 2 * np.arctan(240 / camera.fy))
    assert (info.center_x(), info.center_y()) == pytest.approx(
        (drake_info.center_x(), drake_info.center_y()))


def test_closed_outline_is_uniform_clockwise_and_starts_on_the_grasp_centroid_ray():
    vertices = rectangle_vertices(0.3, 0.1)
    grasp = np.array([-0.12, 0.0])
    points = sample_closed_outline(vertices, K, grasp)
    assert points.shape == (K, 2)
    spacing = np.linalg.norm(np.diff(np.vstack([points, points[:1]]), axis=0), axis=1)
    perimeter = 2 * (0.3 + 0.1)
    # Uniform by arc length: chords equal the arc spacing except where a corner is cut.
    assert np.all(spacing <= perimeter / K + 1e-12)
    assert np.sum(np.isclose(spacing, perimeter / K)) >= K - 4
    area, _ = polygon_area_centroid(points)
    assert area < 0  # clockwise seen from +z
    np.testing.assert_allclose(points[0], [0.15, 0.0], atol=1e-12)  # far end of the ray
    # Same object, grasped at the other end: the start flips with the grasp.
    np.testing.assert_allclose(sample_closed_outline(vertices, K, -grasp)[0], [-0.15, 0.0],
                               atol=1e-12)


def test_l_shaped_outline():
    L_shape = np.array([[0, 0], [0.2, 0], [0.2, 0.05], [0.05, 0.05], [0.05, 0.15], [0, 0.15]])
    points = sample_closed_outline(L_shape, K, np.array([0.18, 0.02]))
    assert polygon_area_centroid(points)[0] < 0
    with pytest.raises(ValueError, match="at least 3"):
        sample_closed_outline(L_shape, 2, np.zeros(2))


def test_sensor_projects_points_of_each_body():
    camera = top_down_camera()
    outline = sample_closed_outline(rectangle_vertices(0.3, 0.1), K, np.zeros(2))
    model = planar_outline_model(1, outline, 0.01)
    sensor = ProjectedContourSensor(camera, model)
    context = sensor.CreateDefaultContext()
    X_WB = RigidTransform(RollPitchYaw(0, 0, 0.3), [0.05, -0.02, 0.0])
    sensor.get_body_poses_input_port().FixValue(context, [RigidTransform(), X_WB])
    contour = sensor.get_contour_output_port().Eval(context)
    p_W = np.column_stack([outline, np.full(K, 0.01)]) @ X_WB.rotation().matrix().T + \
        X_WB.translation()
    np.testing.assert_allclose(contour, camera.project(p_W).ravel())
    # A two-body model (e.g. a cable) uses each point's own body.
    two = ContourModel(np.array([0, 1]), np.zeros((2, 3)))
    np.testing.assert_allclose(project_contour(camera, two, [RigidTransform(), X_WB]),
                               camera.project(np.vstack([np.zeros(3), X_WB.translation()]))
                               .ravel())
    with pytest.raises(ValueError, match="one body index per point"):
        ContourModel(np.array([0]), np.zeros((2, 3)))
