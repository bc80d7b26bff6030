"""The sponge in space (sponge_6dof): the FEM sponge lifted by the arm, its far end on a
post, moved in 6-DoF; its RGB-D contour's depths and its true shape error."""

import json

import numpy as np
import pytest

from diagrams.overrides import Override
from diagrams.scenario import load_scenario
from diagrams.simulate import main
from diagrams.station import OpenLoop, make_station
from systems.contour_depth import curve_depths


def test_the_sponge_starts_lifted_clamped_on_its_post_and_its_depths_are_its_outlines():
    """At the start the top face is level 10 cm above its rest (every one of its 20
    vertices); the RGB-D contour's depths are where each sample's ray meets the deformed
    top face's outline (the projected sensor, exact), a few mm apart at most from the
    plane of the face as it rests."""
    scenario = load_scenario("sponge_6dof", [Override.set("servo.contour=rgbd")])
    loop = OpenLoop(make_station(scenario))
    loop.move_to(scenario.initial_pose_array(), 0.2)
    top = loop.read("object_points").reshape(-1, 3)
    lift = scenario.initial_pose_array()[2] - scenario.object.rest_height()
    np.testing.assert_allclose(top[:, 2], scenario.object.contour_height() + lift, atol=3e-3)
    contour = loop.read("contour")
    K, weight = scenario.servo.num_samples, scenario.servo.depth_weight
    depths = contour[2 * K:] / weight
    station = loop.station
    outline = station.held_object.contour_model.deformable_vertices
    plant_context = station.plant.GetMyContextFromRoot(loop.context)
    vertices = station.plant.get_deformable_body_configuration_output_port().Eval(
        plant_context).value(station.held_object.contour_model.deformable_id).reshape(-1, 3)
    expected = curve_depths(station.camera, contour[:2 * K].reshape(-1, 2), vertices[outline],
                            closed=True)
    np.testing.assert_allclose(depths, expected, rtol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("contour, shape_mm", [("2d", 40.0), ("rgbd", 5.0)])
def test_the_default_scene_converges_and_the_depths_tell_its_shape(tmp_path, contour, shape_mm):
    """``--scenario sponge_6dof`` on its default target (lift 1.5 cm, shift, tilt, twist):
    converged either way; measured 2-D: every sample within 1.7 px but the sponge 23 mm
    off its target shape (another 3-D shape of the same outline), RGB-D: 2.8 mm."""
    assert main(["--scenario", "sponge_6dof", "--contour", contour, "--output",
                 str(tmp_path), "--quiet"]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["status"] == "converged"
    assert result["final_max_sample_error_px"] <= result["max_sample_error_bound_px"]
    assert result["final_shape_error_mm"]["max"] < shape_mm
