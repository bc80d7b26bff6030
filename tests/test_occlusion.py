"""Hidden samples (issue 27): the completion from the PCA window, the occluder's rays, the
gate's OCCLUDED verdict, the visible samples' ASE, and the servo through an occluder."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform

from diagrams.occluder import OccluderConfig
from systems.camera_model import PinholeCamera, look_at
from systems.contour_window import average_sample_error, depth_error
from systems.frame_gate import FrameVerdict
from systems.occluder import OccludedContour, OccluderPath, hidden_by_box, ray_box_entry
from systems.occlusion import ContourCompletion, complete_contour, visible_samples
from systems.pca_feature import PcaFeature, pca_subspace
from systems.servo_config import ServoConfig
from tests.conftest import advance_periodic
from tests.test_faults import TARGET, gate_after

K = 50


def window_of(rng, count: int, per_sample: int = 2) -> np.ndarray:
    """``count`` contours (columns) moving in a 3-dimensional affine subspace."""
    mean = rng.uniform(100, 400, per_sample * K)
    directions = rng.normal(size=(per_sample * K, 3))
    return mean[:, None] + directions @ rng.normal(size=(3, count))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), hidden_fraction=st.floats(0.0, 0.5),
       per_sample=st.sampled_from([2, 3]))
def test_a_contour_in_the_windows_span_is_completed_exactly(seed, hidden_fraction,
                                                            per_sample):
    """Any contour of the window's affine span is its visible rows' least squares: the
    hidden samples come back to round-off (the ridge's 1e-4 aside), the visible ones
    untouched."""
    rng = np.random.default_rng(seed)
    window = window_of(rng, 6, per_sample)
    subspace = pca_subspace(window)
    truth = window @ rng.dirichlet(np.ones(6)) + subspace.basis[:, :3] @ rng.normal(size=3)
    hidden = rng.permutation(K)[:int(hidden_fraction * K)]
    seen = np.ones(K, dtype=bool)
    seen[hidden] = False
    contour = truth.copy()
    contour[:2 * K].reshape(K, 2)[~seen] = np.nan
    if per_sample == 3:
        contour[2 * K:][~seen] = np.nan
    np.testing.assert_array_equal(visible_samples(contour, K), seen)
    completed = complete_contour(contour, seen, subspace.mean, subspace.basis)
    np.testing.assert_allclose(completed, truth, atol=1e-2)
    kept = np.isfinite(contour)
    np.testing.assert_array_equal(completed[kept], contour[kept])


def test_an_undetermined_fit_is_refused():
    rng = np.random.default_rng(0)
    subspace = pca_subspace(window_of(rng, 6))
    seen = np.zeros(K, dtype=bool)
    seen[:2] = True  # 4 visible rows for a rank-5 model
    contour = np.where(np.repeat(seen, 2), 1.0, np.nan)
    assert complete_contour(contour, seen, subspace.mean, subspace.basis) is None


def test_the_visible_samples_ase_is_the_whole_contours_for_equal_errors():
    error = np.tile([3.0, 4.0], K)  # every sample 5 px off
    seen = np.arange(K) % 3 > 0
    assert average_sample_error(TARGET + error, TARGET, K, seen) == pytest.approx(
        average_sample_error(TARGET + error, TARGET, K))
    # A wrong hidden sample does not count; a wrong seen one does.
    wrong = TARGET.copy()
    wrong[0:2] += 100.0
    assert average_sample_error(wrong, TARGET, K, seen) == 0.0
    assert average_sample_error(wrong, TARGET, K, ~seen) > 1.0
    rgbd, target = np.r_[TARGET, np.full(K, 250.0)], np.r_[TARGET, np.full(K, 250.0)]
    rgbd[2 * K] += 2.5  # sample 0's depth 1 cm off at 250 px/m
    assert depth_error(rgbd, target, K, 250.0, seen) == 0.0
    assert depth_error(rgbd, target, K, 250.0, ~seen) > 0.0


def test_the_completion_stage_fills_withholds_and_tells_what_was_seen():
    """FixValue -> Eval: a frame with 30 % hidden is completed from the PCA window's
    outputs, one with 60 % hidden (below min_visible_fraction 0.5) is withheld, and one
    before any window is withheld."""
    config = ServoConfig(occlusion="complete")
    rng = np.random.default_rng(1)
    window = window_of(rng, config.window_size + 1)
    pca = PcaFeature(config)
    pca_context = pca.CreateDefaultContext()
    for column in window.T:
        pca.get_contour_input_port().FixValue(pca_context, column)
        advance_periodic(pca, pca_context)
    completion = ContourCompletion(config)
    context = completion.CreateDefaultContext()
    for port in ("mean_contour", "window_basis", "window_count"):
        completion.GetInputPort(port).FixValue(
            context, pca.GetOutputPort(port).Eval(pca_context))
    truth = window[:, -1] + 0.5 * (window[:, -1] - window[:, 0])
    for hidden, expect in ((15, "completed"), (30, "withheld")):
        contour = truth.copy()
        contour[:2 * hidden] = np.nan
        completion.get_contour_input_port().FixValue(context, contour)
        out = completion.get_contour_output_port().Eval(context)
        seen = completion.get_visibility_output_port().Eval(context)
        assert seen.sum() == K - hidden
        if expect == "completed":
            np.testing.assert_allclose(out, truth, atol=1e-2)
        else:
            assert np.all(np.isnan(out))
    completion.get_window_count_input_port().FixValue(context, [0.0])
    contour = truth.copy()
    contour[:2] = np.nan
    completion.get_contour_input_port().FixValue(context, contour)
    assert np.all(np.isnan(completion.get_contour_output_port().Eval(context)))


def test_the_gate_says_occluded_and_keeps_the_passed_frames_visibility():
    config = ServoConfig(occlusion="complete")
    seen = np.ones(K)
    seen[:10] = 0.0
    gate, context = gate_after([TARGET + 1.0, np.full(2 * K, np.nan)], config)
    assert gate.verdict(context) == FrameVerdict.MISSING  # no visibility input: missing
    gate.get_visibility_input_port().FixValue(context, seen)
    assert gate.verdict(context) == FrameVerdict.OCCLUDED
    gate.get_visibility_input_port().FixValue(context, np.zeros(K))
    assert gate.verdict(context) == FrameVerdict.MISSING  # nothing seen: no contour
    gate.get_contour_input_port().FixValue(context, TARGET + 2.0)
    gate.get_visibility_input_port().FixValue(context, seen)
    np.testing.assert_array_equal(gate.get_visibility_output_port().Eval(context), np.ones(K))
    advance_periodic(gate, context)
    np.testing.assert_array_equal(gate.get_visibility_output_port().Eval(context), seen)


def test_rays_enter_boxes_where_the_slabs_say():
    center, half = np.array([0.0, 0.0, 1.0]), np.array([0.1, 0.2, 0.05])
    rays = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.05, 0.0, 1.0],
                     [0.2, 0.0, 1.0]])
    entry = ray_box_entry(np.zeros(3), rays, center, half)
    np.testing.assert_allclose(entry[[0, 3]], [0.95, 0.95])
    assert np.all(np.isinf(entry[[1, 2, 4]]))  # behind, parallel outside, beside
    assert ray_box_entry(center, rays[:1], center, half)[0] == 0.0  # from inside
    # A camera over the box hides the sample behind it, not the one in front of it.
    camera = PinholeCamera.from_fov(64, 48, 60.0, look_at(np.array([0.0, 0.0, 2.0]),
                                                          np.zeros(3)))
    uv = camera.project(np.zeros((1, 3)))
    assert hidden_by_box(camera, np.repeat(uv, 2, axis=0), np.array([2.0, 0.5]), center,
                         half).tolist() == [True, False]


def test_the_occluded_contour_hides_the_samples_behind_the_bar():
    """A square outline on the floor under a camera, a bar over its left half: the
    samples with x < 0 are hidden (and the hidden fraction says so)."""
    camera = PinholeCamera.from_fov(640, 480, 60.0, look_at(np.array([0.0, 0.0, 2.0]),
                                                            np.zeros(3)))
    corners = np.array([[-0.2, -0.2, 0], [0.2, -0.2, 0], [0.2, 0.2, 0], [-0.2, 0.2, 0.0]])
    t = np.linspace(0, 4, K, endpoint=False)
    points = np.array([corners[int(s)] + (s % 1) * (corners[(int(s) + 1) % 4] - corners[int(s)])
                       for s in t])
    occluded = OccludedContour(camera, K, 4, True, np.array([0.125, 0.5, 0.05]))
    context = occluded.CreateDefaultContext()
    occluded.get_contour_input_port().FixValue(context, camera.project(points).ravel())
    occluded.get_outline_points_input_port().FixValue(context, corners.ravel())
    occluded.get_occluder_pose_input_port().FixValue(context, RigidTransform([-0.125, 0, 1]))
    out = occluded.get_contour_output_port().Eval(context).reshape(K, 2)
    hidden = np.isnan(out[:, 0])
    np.testing.assert_array_equal(hidden, points[:, 0] < -1e-9)
    assert occluded.get_hidden_fraction_output_port().Eval(context)[0] == hidden.mean()


def test_an_occluder_moves_then_stays_and_bad_ones_are_one_line_errors():
    path = OccluderPath((0.1, 0.1, 0.1), (0.0, 0.0, 1.0), (1.0, 0.0, 1.0), 0.5, 1.0)
    np.testing.assert_allclose([path.position(t)[0] for t in (0.0, 1.0, 1.5, 9.0)],
                               [0.0, 0.5, 1.0, 1.0])
    with pytest.raises(ValueError, match="positive size"):
        OccluderPath((0.0, 0.1, 0.1), (0.0, 0.0, 1.0), (1.0, 0.0, 1.0), 0.0, 1.0)
    assert OccluderConfig(size=[0.1, 0.1]).problems() == [
        "occluder needs a size, a start and an end of 3 numbers each"]
    assert "occluder.duration" in OccluderConfig(duration=0.0).problems()[0]
    assert OccluderConfig().camera_problems([0.5, 0.0, 0.0]) == []
    assert "camera is inside" in OccluderConfig().camera_problems([0.0, -0.3, 0.35])[0]
    assert ServoConfig(occlusion="guess").problems() == [
        "occlusion must be one of ('hold', 'complete'), got 'guess'"]


def plate_through_a_bar(occlusion: str, contour: str = "2d", *settings: str, **kinds):
    from diagrams.overrides import Override
    from diagrams.run import run
    from diagrams.scenario import load_scenario

    scenario = load_scenario("plate_6dof", [Override.set(text) for text in (
        f"servo.occlusion={occlusion}", f"servo.contour={contour}", *settings)], **kinds)
    bar = OccluderConfig(size=[0.04, 0.6, 0.04], start=[0.9, -0.22, 0.36],
                         end=[0.35, -0.22, 0.36], start_time=0.3, duration=0.5)
    return run(dataclasses.replace(scenario, occluder=bar, max_iterations=300), seed=0)


@pytest.mark.slow
@pytest.mark.parametrize("contour", ["2d", "rgbd"])
def test_the_plate_converges_behind_a_bar_that_hides_a_third_of_it(contour):
    """The bar comes in after the initialisation and hides about a third of the plate's
    outline at the target: completed from the window, the servo converges there (pose
    within a millimetre); holding on every partial frame, the paper's loop is lost."""
    result = plate_through_a_bar("complete", contour)
    assert result["status"] == "converged"
    assert result["occlusion"]["final_hidden_fraction"] >= 0.25
    assert np.linalg.norm(result["final_pose_error"][:3]) < 1e-3
    assert result["final_shape_error_mm"]["max"] < 1.0
    assert plate_through_a_bar("hold", contour)["status"] == "lost"


@pytest.mark.slow  # a rendered, supersampled run (14 s here)
def test_the_rendered_camera_finds_the_bar_and_the_servo_converges_behind_it():
    """The rendered RGB-D camera (supersampled, sub-pixel, inward depths) tells the
    samples the bar hides by depth: it finds about the share the projection says, and the
    servo converges behind the bar within the wrong-verdict line of the experiments (10 mm
    of the plate's shape; measured 6.1 mm, its depths 1.5 mm RMS off the target's)."""
    result = plate_through_a_bar("complete", "rgbd", "sensor.occlusions=depth",
                                 "camera.supersampling=2", "sensor.edges=subpixel",
                                 "sensor.depth=inward", sensor="rendered")
    occlusion = result["occlusion"]
    assert result["status"] == "converged"
    assert occlusion["final_true_hidden_fraction"] >= 0.25
    assert abs(occlusion["final_hidden_fraction"] - occlusion["final_true_hidden_fraction"]) \
        <= 0.1
    assert result["final_shape_error_mm"]["max"] < 10.0
    assert result["final_depth_error_mm"] < 3.0


# The camera's side: a blue plate on a table at 1 m, a grey bar at 0.6 m across one end.
PLATE = np.array([[200.0, 200.0], [420.0, 200.0], [420.0, 270.0], [200.0, 270.0]])
GRASP = np.array([215.0, 235.0])
BAR_COLUMNS = (380, 440)


def camera_images(bar: bool, shift: float = 0.0, stretch: float = 1.0):
    """(rgb, depth) of the plate moved ``shift`` px right and ``stretch``ed along its
    length from its left end, with or without the bar."""
    import cv2

    rgb = np.full((480, 640, 3), (216, 216, 204), np.uint8)
    depth = np.full((480, 640), 1.2, np.float32)
    plate = PLATE.copy()
    plate[:, 0] = PLATE[0, 0] + stretch * (PLATE[:, 0] - PLATE[0, 0])
    corners = np.round((plate + [shift, 0.0]) * 16).astype(np.int32)
    cv2.fillPoly(rgb, [corners], (25, 75, 230), cv2.LINE_8, 4)
    cv2.fillPoly(depth, [corners], 1.0, cv2.LINE_8, 4)
    if bar:
        rgb[:, BAR_COLUMNS[0]:BAR_COLUMNS[1]] = (140, 140, 150)
        depth[:, BAR_COLUMNS[0]:BAR_COLUMNS[1]] = 0.6
    return rgb, depth


def extracted(rgb, depth, previous=None, target=None):
    from systems.appearance import BLUE_HSV
    from systems.occluded_outline import extract_occluded_contour

    return extract_occluded_contour(rgb, depth, GRASP, K, *BLUE_HSV, (0.06, 4.9), previous,
                                    target=target)


def test_the_bars_edge_is_hidden_and_the_plates_own_edges_are_seen():
    from systems.appearance import BLUE_HSV
    from systems.image_stage import segment_hsv
    from systems.occluded_outline import blob_outlines, hidden_outline_points

    rgb, depth = camera_images(bar=True)
    outline = blob_outlines(segment_hsv(rgb, *BLUE_HSV), 200.0)[0]
    hidden = hidden_outline_points(outline, depth, 0.06, 4.9)
    on_bar = outline[:, 0] > BAR_COLUMNS[0] - 2
    assert hidden[on_bar].all()  # the cut along the bar
    assert not hidden[outline[:, 0] < BAR_COLUMNS[0] - 8].any()  # the plate's own edges


def test_a_plate_seen_edge_on_is_not_taken_for_an_occluder():
    """Seen at a grazing angle only the plate's lit side face is segmented: a strip three
    pixels high, its unlit top face beyond (farther) and the table below, one row of
    which the blurred mask takes in. Nothing there is nearer than the plate: nothing is
    hidden (the depth 3 px inside is the table's, the one a pixel inside the plate's)."""
    from systems.occluded_outline import blob_outlines, hidden_outline_points

    depth = np.full((480, 640), 1.3, np.float32)  # the table
    depth[180:200, 200:420] = 1.02  # the top face, receding
    depth[200:203, 200:420] = 1.0  # the side face
    mask = np.zeros((480, 640), bool)
    mask[200:204, 200:420] = True  # the side face and a row of the table
    outline = blob_outlines(mask.astype(np.uint8) * 255, 200.0)[0]
    assert not hidden_outline_points(outline, depth, 0.06, 4.9, mask).any()
    depth[190:200, 300:340] = 0.6  # a bar in front of the top face, over the strip's edge
    hidden = hidden_outline_points(outline, depth, 0.06, 4.9, mask)
    assert hidden[(outline[:, 0] > 305) & (outline[:, 0] < 335) & (outline[:, 1] < 201)].all()
    assert not hidden[outline[:, 0] < 290].any()


def rectangle_outline(corners: np.ndarray) -> np.ndarray:
    """A closed outline through ``corners`` (4 x 2), about a pixel between points."""
    edges = [np.linspace(a, b, int(np.ceil(np.linalg.norm(b - a))), endpoint=False)
             for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True)]
    return np.vstack(edges)


def test_the_registration_places_a_hidden_end_by_the_seen_part_alone():
    """The plate turned 3 degrees, scaled by 2 % and moved, its right third hidden: the
    registered outline puts the hidden end where it is (a similarity: nothing the seen
    part leaves open), whatever homography the iterations start from (no memory of the
    path); an outline that is not the remembered one moved is refused."""
    from systems.occluded_outline import _mapped, registered

    reference = rectangle_outline(PLATE)
    angle, scale = np.radians(3.0), 1.02
    turn = scale * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    truth = np.eye(3)
    truth[:2, :2], truth[:2, 2] = turn, [6.0, -4.0]
    current = _mapped(truth.ravel()[:8], reference)[0]
    seen = current[reference[:, 0] < 350.0]
    ends = []
    for start in (np.eye(3), np.array([[1.01, 0.02, 4.0], [-0.01, 0.99, -2.0],
                                       [1e-5, -1e-5, 1.0]])):
        homography = registered(reference, seen, start)
        ends.append(_mapped((homography / homography[2, 2]).ravel()[:8], reference)[0])
    hidden = reference[:, 0] >= 350.0
    assert np.abs(ends[0][hidden] - current[hidden]).max() < 0.05
    np.testing.assert_allclose(ends[0], ends[1], atol=1e-3)
    strip = rectangle_outline(np.array([[200.0, 265.0], [420.0, 265.0], [420.0, 270.0],
                                        [200.0, 270.0]]))
    assert registered(reference, strip, np.eye(3)) is None


def test_a_plate_seen_whole_then_behind_a_bar_keeps_its_seen_samples():
    """At rest, the bar arriving changes no seen sample (the whole outline remembered,
    registered onto the seen stretches, fills the hidden one), hides the samples behind
    it, and moved 3 px the seen samples follow within a tenth of a pixel of the whole
    plate's own; with no memory the seen samples slide (the first frame only)."""
    whole, status, memory, share = extracted(*camera_images(bar=False))
    assert status == 0 and share == 0.0
    cut, _, _, share = extracted(*camera_images(bar=True), memory)
    seen = np.isfinite(cut.reshape(K, 2)[:, 0])
    behind = whole.reshape(K, 2)[:, 0] > BAR_COLUMNS[0]
    np.testing.assert_array_equal(~seen, behind)
    assert share == pytest.approx(behind.mean())
    np.testing.assert_allclose(cut.reshape(K, 2)[seen], whole.reshape(K, 2)[seen], atol=1e-9)
    moved_whole = extracted(*camera_images(bar=False, shift=-3.0))[0].reshape(K, 2)
    moved = extracted(*camera_images(bar=True, shift=-3.0), memory)[0].reshape(K, 2)
    seen = np.isfinite(moved[:, 0])
    assert np.abs(moved[seen] - moved_whole[seen]).max() < 0.1
    forgetful = extracted(*camera_images(bar=True, shift=-3.0))[0].reshape(K, 2)
    assert np.nanmax(np.abs(forgetful - moved_whole)) > 1.0


def test_at_the_target_behind_a_bar_the_seen_samples_are_the_targets():
    """The last whole outline seen 8 % longer than the plate is now: filled from it, the
    hidden end is misplaced and the seen samples slide along the outline; filled from the
    target's own outline (the run's target is where the plate is), they are the target's
    samples."""
    from systems.occluded_outline import TargetOutline

    target, _, recorded, _ = extracted(*camera_images(bar=False))
    memory = extracted(*camera_images(bar=False, stretch=1.08))[2]
    behind = camera_images(bar=True)
    seen = np.isfinite(extracted(*behind, memory)[0].reshape(K, 2)[:, 0])
    slid = extracted(*behind, memory)[0].reshape(K, 2)[seen]
    assert np.abs(slid - target.reshape(K, 2)[seen]).max() > 0.5
    told = TargetOutline(recorded[0], target.reshape(K, 2))
    cut = extracted(*behind, memory, told)[0].reshape(K, 2)
    seen = np.isfinite(cut[:, 0])
    np.testing.assert_array_equal(~seen, target.reshape(K, 2)[:, 0] > BAR_COLUMNS[0])
    np.testing.assert_allclose(cut[seen], target.reshape(K, 2)[seen], atol=1e-6)


def test_the_occluded_extractor_system_and_its_one_line_errors():
    from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

    from systems.appearance import BLUE_HSV
    from systems.occluded_outline import OccludedContourExtractor

    system = OccludedContourExtractor(K, *BLUE_HSV, (0.06, 4.9), period=None)
    context = system.CreateDefaultContext()
    rgb, depth = camera_images(bar=True)
    color = ImageRgba8U(640, 480)
    color.mutable_data[:, :, :3] = rgb
    color.mutable_data[:, :, 3] = 255
    image = ImageDepth32F(640, 480)
    image.mutable_data[:, :, 0] = depth
    system.get_color_image_input_port().FixValue(context, color)
    system.get_depth_image_input_port().FixValue(context, image)
    system.get_grasp_point_input_port().FixValue(context, GRASP)
    contour = system.get_contour_output_port().Eval(context)
    assert 0 < np.isnan(contour).sum() < contour.size
    assert system.get_hidden_fraction_output_port().Eval(context)[0] > 0.1
    assert system.get_object_outline_output_port().Eval(context).shape == (0, 2)  # not whole
    with pytest.raises(ValueError, match="a target outline is"):
        system.set_target_outline(context, np.zeros((3, 2)), np.zeros(2 * K))
    system.set_target_outline(context, rectangle_outline(PLATE), np.zeros(3 * K))  # RGB-D
    clone, fresh = context.Clone(), system.CreateDefaultContext()
    told = clone.get_abstract_parameter(0).get_value()  # the Context carries it, cloned
    np.testing.assert_array_equal(told.outline, rectangle_outline(PLATE))
    assert not hasattr(fresh.get_abstract_parameter(0).get_value(), "outline")
    image.mutable_data[:, :, 0] = camera_images(bar=False)[1]
    color.mutable_data[:, :, :3] = camera_images(bar=False)[0]
    system.get_color_image_input_port().FixValue(context, color)
    system.get_depth_image_input_port().FixValue(context, image)
    assert len(system.get_object_outline_output_port().Eval(context)) > 500
    system.get_depth_image_input_port().FixValue(context, ImageDepth32F(320, 240))
    with pytest.raises(ValueError, match="one camera's two images"):
        system.get_contour_output_port().Eval(context)


def test_completion_without_hidden_samples_is_the_papers_loop_bit_for_bit():
    """Nothing hidden, nothing completed: servo.occlusion complete runs the same servo
    as hold (the committed results' loop), iteration for iteration."""
    from diagrams.overrides import Override
    from diagrams.run import run
    from diagrams.scenario import load_scenario

    results = [run(load_scenario("box", [Override.set(f"servo.occlusion={mode}"),
                                         Override.set("max_iterations=60")]), seed=3)
               for mode in ("hold", "complete")]
    assert results[0]["ase"] == results[1]["ase"]
    assert results[0]["final_pose"] == results[1]["final_pose"]
    assert results[1]["frames"]["occluded"] == 0
