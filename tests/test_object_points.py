"""The true shape error: the object's points from the simulator's ground truth (a plate's
corners, a cable's nodes, the sponge's top face), at the end of a run against the target."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from diagrams.cable_geometry import segment_length
from diagrams.run import run
from diagrams.scenario import load_scenario
from diagrams.station import OpenLoop, make_station, record_target
from systems.object_points import ShapePoints, shape_error


def test_the_shape_error_is_the_distance_point_by_point():
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    moved = points + [[0.003, 0.004, 0.0], [0.0, 0.0, 0.0]]  # 5 mm, then 0
    assert shape_error(moved, points) == pytest.approx({"max": 5.0, "rms": 5.0 / np.sqrt(2)})
    assert shape_error(moved.ravel(), points.ravel()) == shape_error(moved, points)
    for unknown in (None, points[:1], np.full_like(points, np.nan)):
        assert shape_error(moved, unknown) is None and shape_error(unknown, moved) is None
    with pytest.raises(ValueError, match="one body index per point"):
        ShapePoints(np.zeros(3, dtype=int), np.zeros((2, 3)))


@settings(max_examples=50, deadline=None)
@given(arrays(float, (7, 3), elements=st.floats(-1, 1)),
       arrays(float, 3, elements=st.floats(-0.1, 0.1)))
def test_a_translated_object_is_off_by_the_translation_at_every_point(points, offset):
    error = shape_error(points + offset, points)
    distance = 1e3 * np.linalg.norm(offset)
    assert error["max"] == pytest.approx(distance, abs=1e-9)
    assert error["rms"] == pytest.approx(distance, abs=1e-9)


def planar_motion(points: np.ndarray, pivot: np.ndarray, offset) -> np.ndarray:
    """Points of a rigid body moved by (dx, dy, dtheta) about ``pivot`` (x, y)."""
    dx, dy, dtheta = offset
    c, s = np.cos(dtheta), np.sin(dtheta)
    moved = points.copy()
    relative = points[:, :2] - pivot
    moved[:, :2] = pivot + relative @ np.array([[c, s], [-s, c]]) + [dx, dy]
    return moved


def test_the_plates_points_are_its_top_corners_and_move_with_the_gripper():
    """The box's shape points are its top face's corners (length x width, at the contour
    height); moved by (dx, dy, dtheta) about the grasp point, each lands where rigid motion
    puts it, and the shape error is that motion's largest corner displacement."""
    box = load_scenario("box")
    loop = OpenLoop(make_station(box))
    start = loop.read("object_points").reshape(-1, 3)
    assert start.shape == (4, 3)
    np.testing.assert_allclose(start[:, 2], box.object.contour_height(), atol=1e-9)
    sides = np.linalg.norm(np.diff(np.vstack([start, start[:1]]), axis=0), axis=1)
    np.testing.assert_allclose(sorted(sides), sorted([box.object.width] * 2 +
                                                     [box.object.length] * 2), atol=1e-9)
    offset = np.array([0.03, -0.02, 0.4])
    recorded = record_target(box, box.initial_pose_array() + offset)
    expected = planar_motion(start, box.initial_pose_array()[:2], offset)
    np.testing.assert_allclose(recorded.object_points.reshape(-1, 3), expected, atol=1e-6)
    assert shape_error(recorded.object_points, start)["max"] == pytest.approx(
        1e3 * np.linalg.norm(expected - start, axis=1).max(), abs=1e-3)


def test_the_cables_points_are_its_nodes_one_segment_apart():
    """The cable's shape points are its N + 1 nodes: the first at the clamp, each one
    segment length from the next (rigid segments), the last at the gripper."""
    cable = load_scenario("cable")
    loop = OpenLoop(make_station(cable))
    nodes = loop.read("object_points").reshape(-1, 3)
    config = cable.object
    assert nodes.shape == (config.num_segments + 1, 3)
    np.testing.assert_allclose(nodes[0, :2], config.left_tip[:2], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(np.diff(nodes, axis=0), axis=1),
                               segment_length(config.length, config.num_segments), rtol=1e-6)
    np.testing.assert_allclose(nodes[-1, :2], loop.read("gripper_pose")[:2], atol=1e-4)


def test_the_sponges_points_are_its_whole_top_face():
    """Every vertex of the sponge's top face (4 x 3 cells: 5 x 4 vertices), not only its
    outline's 14: the face's inside bends too."""
    sponge = load_scenario("sponge")
    points = OpenLoop(make_station(sponge)).read("object_points").reshape(-1, 3)
    assert points.shape == (20, 3)
    np.testing.assert_allclose(points[:, 2], sponge.object.contour_height(), atol=1e-6)


def test_a_run_reports_its_true_shape_error_and_none_where_it_cannot_know_it():
    """A converged box run: the final shape error is the rigid motion of its final pose
    error (the corners' largest displacement), and about what its largest sample error
    is in the plate's plane (px x depth / fx: 1.46 px, 2.63 mm); the termination's beside
    it; one per iteration. A target contour given (not recorded): no shape to compare,
    null."""
    box = load_scenario("box")
    offset = np.array([0.05, 0.03, 0.2])
    result = run(box, seed=0, target_offset=offset)
    assert result["converged"]
    final = result["final_shape_error_mm"]
    depth = box.camera.position[2] - box.object.contour_height()
    mm_per_px = 1e3 * depth / make_station(box).camera.fx
    assert 0.0 < final["rms"] <= final["max"] <= 1.5 * mm_per_px * \
        result["final_max_sample_error_px"]
    assert result["termination_shape_error_mm"]["max"] <= 1.5 * mm_per_px * \
        result["termination_max_sample_error_px"]
    shape = result["shape_error_mm"]
    assert len(shape) == len(result["ase"]) and shape[0] > 10.0  # it started far off
    assert shape_error(result["final_object_points"], result["target_object_points"]) == \
        pytest.approx(final)  # the points themselves, 4 corners each
    target = record_target(box, box.initial_pose_array() + offset).object_points.reshape(-1, 3)
    pivot = np.asarray(result["target_pose"][:2])
    corners = planar_motion(target, pivot, result["final_pose_error"])
    assert final["max"] == pytest.approx(
        1e3 * np.linalg.norm(corners - target, axis=1).max(), abs=0.01)
    box.max_iterations = 8
    given_target = run(box, seed=0, target_offset=offset,
                       target_contour=np.array(result["target_contour"]))
    assert given_target["final_shape_error_mm"] is None
    assert given_target["shape_error_mm"] is None and given_target["final_object_points"] is None

