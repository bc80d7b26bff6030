"""The spatial servo on a station: RGB-D contours (exact, and from depth images with
holes), the plate_6dof scenario and its bad input, closed loops with the projected sensor."""

import contextlib
import json

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.sensors import ImageDepth32F

from diagrams.overrides import Override
from diagrams.run import run
from diagrams.scenario import load_scenario
from diagrams.simulate import main
from diagrams.station import OpenLoop, make_station, record_contour_at
from systems.camera_model import PinholeCamera
from systems.contour_depth import (
    ImageContourDepth,
    plane_depths,
    repaired_depths,
    rgbd_contour,
    sampled_depths,
)
from systems.pose_space import SPATIAL

K = 50


def rgbd(*settings):
    return load_scenario("plate_6dof", [Override.set(text) for text in
                                        ("servo.contour=rgbd", *settings)])


def test_plane_depths_are_the_depths_of_the_points_that_project_there():
    camera = PinholeCamera.from_fov(640, 480, 60.0, RigidTransform(
        RotationMatrix.MakeXRotation(2.5), [0.3, -0.4, 0.8]))
    normal = RotationMatrix.MakeYRotation(0.3).matrix()[:, 2]
    # Points on the tilted plane through (0.2, 0.1, 0.1), and their depths along the axis.
    in_plane = np.linalg.svd(normal[None, :])[2][1:]
    points = np.array([0.2, 0.1, 0.1]) + np.random.default_rng(0).uniform(
        -0.1, 0.1, (20, 2)) @ in_plane
    X_CW = camera.X_WC.inverse()
    depths = (points @ X_CW.rotation().matrix().T + X_CW.translation())[:, 2]
    found = plane_depths(camera, camera.project(points), np.array([0.2, 0.1, 0.1]), normal)
    np.testing.assert_allclose(found, depths, rtol=1e-12)


def test_depths_come_from_the_nearest_valid_pixel_and_holes_are_repaired_or_rejected():
    image = np.full((40, 60), 1.0)
    image[10:20, 10:20] = 0.7  # the object, in front of the table
    image[30:, :] = np.inf  # out of range
    uv = np.array([[9.0, 15.0], [30.0, 35.0], [40.0, 5.0]])  # an edge, a hole, the table
    np.testing.assert_array_equal(sampled_depths(image, uv, 0.1, 3.0), [0.7, np.nan, 1.0])
    # A sample off the image has no depth (its window is not wrapped round to the far side).
    assert np.isnan(sampled_depths(image, np.array([[-10.0, 5.0], [5.0, -10.0]]), 0.1, 3.0)).all()
    assert np.array_equal(repaired_depths(np.array([1.0, np.nan, 3.0, 4.0]), closed=True,
                                          max_invalid_fraction=0.25), [1.0, 2.0, 3.0, 4.0])
    # Around a closed contour the last sample's neighbours are the first and the one before.
    assert repaired_depths(np.array([2.0, 1.0, 3.0, np.nan]), True, 0.25)[-1] == 2.5
    assert repaired_depths(np.array([1.0, np.nan, np.nan, 4.0]), True, 0.25) is None
    assert np.all(np.isnan(rgbd_contour(np.zeros(2 * K), None, 500.0)))


def test_a_depth_image_with_holes_everywhere_is_a_rejected_frame_never_nan_in_a_contour():
    system = ImageContourDepth(K, 500.0, True, (0.06, 4.9))
    context = system.CreateDefaultContext()
    angles = np.linspace(0, 2 * np.pi, K, endpoint=False)
    contour = np.column_stack([320 + 50 * np.cos(angles), 240 + 40 * np.sin(angles)]).ravel()
    system.get_contour_input_port().FixValue(context, contour)
    holes = ImageDepth32F(640, 480)  # every pixel 0: no valid depth
    system.get_depth_image_input_port().FixValue(context, holes)
    assert np.all(np.isnan(system.get_rgbd_contour_output_port().Eval(context)))
    assert system.get_invalid_depths_output_port().Eval(context)[0] == K
    full = ImageDepth32F(640, 480)
    full.mutable_data[:] = 0.9
    full.mutable_data[240, 370] = np.inf  # one hole, under one sample only
    system.get_depth_image_input_port().FixValue(context, full)
    out = system.get_rgbd_contour_output_port().Eval(context)
    np.testing.assert_array_equal(out[:2 * K], contour)
    np.testing.assert_allclose(out[2 * K:], 500.0 * 0.9, rtol=1e-6)


def test_the_plate_6dof_target_is_the_initial_pose_turned_in_the_world_frame():
    scenario = load_scenario("plate_6dof")
    assert scenario.servo.pose_space is SPATIAL
    pose = scenario.target_pose([0.01, 0.0, 0.02, 0.0, 0.2, 0.0])
    np.testing.assert_allclose(pose[:3], np.array(scenario.initial_pose[:3]) + [0.01, 0, 0.02])
    np.testing.assert_allclose(SPATIAL.readable(pose)[3:], [0.0, 0.2, 0.0], atol=1e-12)
    loop = OpenLoop(make_station(scenario, tracking=False))
    assert np.abs(SPATIAL.error(loop.read("gripper_pose"),
                                scenario.initial_pose_array())).max() < 1e-4
    loop.move_to(pose, 1.0)  # the arm reaches a tilted pose through differential IK
    error = SPATIAL.error(loop.read("gripper_pose"), pose)
    assert np.abs(error[:3]).max() < 3e-4 and np.abs(error[3:]).max() < 2e-3


def test_a_tilt_beyond_the_workspace_or_into_the_table_is_a_clear_error():
    scenario = load_scenario("plate_6dof")
    with pytest.raises(ValueError, match="outside the workspace"):
        record_contour_at(scenario, scenario.target_pose([0, 0, 0, 0.9, 0, 0]))
    with pytest.raises(ValueError, match="into the table"):
        record_contour_at(scenario, scenario.target_pose([0, 0, -0.05, 0, 0.3, 0]))


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_plate_6dof_runs_from_the_cli_and_reports_readable_poses(tmp_path):
    """The scenario's own target (lift 3 cm, shift, tilt 0.15 / -0.1 rad, turn 0.2 rad),
    the 2-D contour, the projected sensor: converged below the 0.1 px threshold (measured:
    43 iterations, 0.08 mm and 0.3 mrad from the target: the arm's own sag)."""
    out = tmp_path / "plate"
    assert main(["--scenario", "plate_6dof", "--output", str(out), "--quiet"]) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "converged" and result["final_ase"] < 0.1
    assert len(result["target_offset"]) == len(result["final_pose"]) == 6
    np.testing.assert_allclose(result["target_pose"][3:], [0.15, -0.1, 0.2], atol=1e-9)
    error = np.array(result["final_pose_error"])
    assert np.linalg.norm(error[:3]) < 1e-3 and np.abs(error[3:]).max() < 5e-3
    assert set(result["tracking_error"]["servoing"]) == {
        "position_mm_max", "position_mm_median", "rotation_mrad_max", "rotation_mrad_median"}
    assert result["tracking_error"]["servoing"]["position_mm_median"] < 1.0


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_the_rgbd_contour_servos_the_plate_too():
    """The same target with the RGB-D contour (the exact depth at each sample): converged
    (measured: 31 iterations, 0.15 mm and 0.34 mrad from the target), and result.json says
    how far the depths are from the target's (measured: 33 mm at the first iteration,
    0.06 mm at the end)."""
    result = run(rgbd())
    error = np.array(result["final_pose_error"])
    assert result["status"] == "converged" and result["final_ase"] < 0.1
    assert np.linalg.norm(error[:3]) < 4e-3 and np.abs(error[3:]).max() < 0.015
    depth = result["depth_error_mm"]
    assert len(depth) == len(result["ase"])
    assert result["final_depth_error_mm"] == depth[result["final_ase_iteration"]]
    # The plate's depths differ by at most its tilt over its size plus the position error.
    assert result["final_depth_error_mm"] < 0.1 * depth[0]
    assert result["final_depth_error_mm"] < 1e3 * (np.linalg.norm(error[:3]) +
                                                   0.3 * np.abs(error[3:]).max())


def test_the_depth_error_is_the_rms_depth_difference_and_absent_without_depth():
    from systems.contour_window import depth_error

    rng = np.random.default_rng(0)
    target = np.concatenate([rng.uniform(0, 640, 2 * K), 500.0 * rng.uniform(0.8, 1.2, K)])
    shifted = target.copy()
    shifted[2 * K:] += 500.0 * 0.002  # every sample 2 mm deeper
    assert depth_error(shifted, target, K, 500.0) == pytest.approx(0.002)
    assert np.isnan(depth_error(target[:2 * K], target[:2 * K], K, 500.0))
    assert "depth_error_mm" not in run(load_scenario("plate_6dof", [
        Override.set("max_iterations=12")]))


@pytest.mark.slow
def test_the_measured_pose_window_is_what_makes_the_spatial_servo_accurate():
    """The same target, the 2-D contour: with the commanded poses in the estimator's
    window (the paper's r + dr) the servo stalls at 0.18 px, the plate 33 mm and 60 mrad
    off (the arm lags the initial motions' rotations, and the estimate is of motions that
    did not happen); with the measured poses it converges 0.1 mm off."""
    commanded = run(load_scenario("plate_6dof", [Override.set("estimator_pose=commanded")]))
    measured = run(load_scenario("plate_6dof"))
    assert measured["status"] == "converged" and commanded["status"] != "converged"
    position = [np.linalg.norm(np.array(r["final_pose_error"])[:3]) for r in (commanded,
                                                                               measured)]
    assert position[1] < 1e-3 < 0.01 < position[0]


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_an_arm_that_cannot_follow_its_commands_is_reported_not_blamed_on_the_camera():
    """An arm whose joints may move at 1e-4 of their speed limits (differential IK cannot
    follow any servo command): the servo's commands are counted as unfollowed and the run
    ends robot_not_following, not lost (a frozen camera) or converged."""
    from diagrams.results import unfollowed_commands

    scenario = load_scenario("plate_6dof", [Override.set("max_iterations=80")])
    target = record_contour_at(scenario, scenario.target_pose(scenario.target_offset))
    stuck = load_scenario("plate_6dof", [Override.set("robot.velocity_limit_fraction=1e-4"),
                                         Override.set("max_iterations=80")])
    result = run(stuck, 0, target_contour=target)
    assert result["status"] == "robot_not_following" and not result["converged"]
    assert result["unfollowed_commands"] > 10 and result["first_unfollowed_iteration"] == 0
    # The pure rule: a robot that stays put misses a visible command; one that gets there
    # does not; a command that asks for no visible move is never missed.
    here = scenario.initial_pose_array()
    there = SPATIAL.step(here, [0.005, 0, 0, 0, 0, 0])
    assert unfollowed_commands(np.array([here, here]), np.array([there]), SPATIAL) == [0]
    assert unfollowed_commands(np.array([here, there]), np.array([there]), SPATIAL) == []
    assert unfollowed_commands(np.array([here, here]), np.array([here]), SPATIAL) == []


@pytest.mark.slow
def test_a_target_sweep_of_a_spatial_scenario_draws_six_value_offsets(capsys):
    from benchmarks.target_sweep import main as sweep

    assert sweep(["--scenario", "plate_6dof", "--targets", "2", "--workers", "0",
                  "--max-translation", "0.02", "--max-rotation", "0.1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "dpitch" in out and "2/2 converged" in out


def _cell(successes, position_mm, rotation_mrad, runs=20):
    return {"successes": successes, "runs": runs, "median_position_error_mm": position_mm,
            "median_rotation_error_mrad": rotation_mrad}


def test_the_spatial_verdict_reads_the_factor_two_both_ways_and_counts_successes():
    from benchmarks.experiments.spatial import spatial_verdict

    goal = _cell(20, 0.1, 1.0)
    text = spatial_verdict({"targets": 20, "cells": {
        "projected/rgbd/adaptive": goal, "rendered/rgbd/adaptive": _cell(15, 2.1, 25.0)}})
    assert text.startswith("Goal (projected, adaptive, RGB-D: >= 18/20 converged")
    assert "met (20/20, 0.1 mm, 1 mrad)" in text
    assert "of the goal's bounds: yes (<= 10.0 mm and <= 60.0 mrad)" in text
    assert "of the projected cell's errors: no (<= 0.2 mm and <= 2.0 mrad)" in text
    assert text.endswith(">= 18/20 converged: no.")
    text = spatial_verdict({"targets": 20, "cells": {
        "projected/rgbd/adaptive": _cell(17, 0.1, 1.0),
        "rendered/rgbd/adaptive": _cell(19, 0.15, 70.0)}})
    assert "NOT met (17/20" in text and "goal's bounds: no" in text
    assert "projected cell's errors: no" in text and text.endswith("converged: yes.")


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_a_camera_that_projects_exactly_resolves_every_pose():
    """vision_resolution on the projected sensor: the contour is the exact projection at
    every pose, so its error and the error's change are zero (the rendered camera's are
    what spatial_variants measures)."""
    from benchmarks.experiments.spatial import vision_resolution

    figures = vision_resolution("projected", poses=1)
    assert figures["median_error_px"] == 0 and figures["p90_change_px"] == 0
    assert figures["median_depth_error_mm"] == 0 and figures["median_depth_change_mm"] == 0


def test_the_depth_weight_default_is_the_one_the_committed_sweep_picks():
    """docs/results/results.json's depth_weights (validation targets): its rule's pick is
    ServoConfig's default, so the default is measured, not argued."""
    from pathlib import Path

    from benchmarks.experiments.spatial import chosen_weight
    from diagrams.servo import ServoConfig

    numbers = json.loads((Path(__file__).parents[1] / "docs" / "results" /
                          "results.json").read_text())["depth_weights"]
    assert chosen_weight(numbers) == ServoConfig().depth_weight
    # The rule on made-up cells: most rendered successes, then the lower position error.
    cells = {f"rendered/{w}": {"sensor": "rendered", "weight": w, "successes": n,
                               "median_position_error_mm": e}
             for w, n, e in ((100, 18, 3.0), (250, 19, 2.5), (500, 19, 2.0), (1000, 5, 1.0))}
    assert chosen_weight({"cells": cells}) == 500


def test_an_rgbd_run_takes_a_target_contour_of_3k_numbers(tmp_path, capsys):
    """A real arm's RGB-D run starts from a target file: 3K numbers (the pixels, then the
    weighted depths, as the station gives them) are taken; 2K are refused in one line
    that says what is needed."""
    K = 50
    for count, code in ((3 * K, 0), (2 * K, 2)):
        path = tmp_path / f"target_{count}.json"
        path.write_text(json.dumps([300.0] * count))
        with pytest.raises(SystemExit) if code else contextlib.nullcontext():
            assert main(["--scenario", "plate_6dof", "--contour", "rgbd", "--target-contour",
                         str(path), "--output", str(tmp_path / "out"), "--check"]) == 0
        err = capsys.readouterr().err
        if code:
            assert err.count("\n") == 1 and "3K = 150 numbers" in err and "holds 100" in err


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_garbage_frames_do_not_make_a_wrong_pose_converged():
    """plate_6dof, RGB-D, 5 % garbage frames: under the ASE alone it ended "converged" at
    0.095 px with the plate 10 mm / 51 mrad off. Converged now means every sample within
    the sensor's bound too, and the plate is then where a user asks a camera to put it
    (within sample_error_bounds' 5 mm and 25 mrad)."""
    from systems.fault_injector import Fault

    result = run(rgbd(), faults=[Fault.parse("garbage:0.05")])
    assert result["frames"]["outlier"] > 0  # the faults were there
    if result["converged"]:
        assert result["final_max_sample_error_px"] <= result["max_sample_error_bound_px"]
        error = np.asarray(result["final_pose_error"])
        assert np.linalg.norm(error[:3]) < 0.005 and np.linalg.norm(error[3:]) < 0.025
