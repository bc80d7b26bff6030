"""A cable behind an occluder (issue 27): the samples the depth image says are hidden,
the seen ones where they are, and the extractor's memory in its Context."""
import numpy as np
import pytest

from systems.contour_extractor import extract_open_contour
from systems.image_stage import ExtractionStatus
from systems.occluded_centre_line import OccludedOpenContourExtractor, occluded_centre_line
from systems.segmentation import Segmentation, segment

K = 50
DEPTHS = (0.06, 4.9)
#: A cable: a half circle of radius 120 px about (320, 240), 6 px thick, at 1.0 m on a
#: table at 1.2 m; the bar: 40 px wide across it at 0.6 m, as dark as the cable.
CENTRE, RADIUS = np.array([320.0, 240.0]), 120.0


def cable_images(bar: bool, shift: float = 0.0):
    import cv2

    angles = np.linspace(np.pi, 2 * np.pi, 400)
    curve = CENTRE + [shift, 0.0] + RADIUS * np.column_stack([np.cos(angles), np.sin(angles)])
    rgb = np.full((480, 640, 3), (200, 200, 190), np.uint8)
    depth = np.full((480, 640), 1.2, np.float32)
    points = np.round(curve * 16).astype(np.int32)
    cv2.polylines(rgb, [points], False, (25, 25, 25), 6, cv2.LINE_8, 4)
    cv2.polylines(depth, [points], False, 1.0, 6, cv2.LINE_8, 4)
    if bar:
        rgb[:, 300:340] = (40, 40, 45)
        depth[:, 300:340] = 0.6
    return rgb, depth, np.concatenate([curve[0], curve[-1]])


def extract(rgb, depth, ends, memory):
    mask = segment(rgb, Segmentation("dark"), ends.reshape(2, 2))
    return occluded_centre_line(mask, depth, ends, K, memory, DEPTHS)


def test_the_samples_under_a_bar_are_hidden_and_the_seen_ones_stay_where_they_are():
    """The cable seen whole, then the same cable behind a bar as dark as itself: the
    samples over the bar (and a sample's width of its edges) are hidden, the others
    within half a pixel of where the whole cable put them (0.15 px on average); the
    first frame (no memory) and a frame with nothing in front are the plain extraction,
    bit for bit."""
    rgb, depth, ends = cable_images(bar=False)
    plain = extract_open_contour(rgb, ends, K)
    first = extract(rgb, depth, ends, None)
    np.testing.assert_array_equal(first.contour, plain[0])
    again = extract(rgb, depth, ends, first.memory)
    np.testing.assert_array_equal(again.contour, plain[0])
    assert again.hidden_fraction == 0.0
    rgb, depth, _ = cable_images(bar=True)
    assert extract_open_contour(rgb, ends, K)[1] != ExtractionStatus.OK  # cut in two
    behind = extract(rgb, depth, ends, first.memory)
    assert behind.status == ExtractionStatus.OK
    samples = plain[0].reshape(K, 2)
    under = (samples[:, 0] > 300 - 3) & (samples[:, 0] < 340 + 3)
    hidden = np.isnan(behind.contour.reshape(K, 2)[:, 0])
    assert np.all(hidden[under]) and hidden.sum() <= under.sum() + 2
    assert behind.hidden_fraction == pytest.approx(hidden.mean())
    seen = np.linalg.norm(behind.contour.reshape(K, 2)[~hidden] - samples[~hidden], axis=1)
    assert seen.max() < 0.5 and seen.mean() < 0.15
    np.testing.assert_allclose(behind.whole.reshape(K, 2)[hidden], samples[hidden], atol=0.6)


def test_the_cable_moved_behind_the_bar_keeps_its_seen_samples_on_it():
    """Remembered 4 px to the left, the cable behind the bar: its seen samples lie near the
    moved cable's centre line (its plain extraction seen whole: within a pixel, 0.4 px on
    average; measured 0.74 and 0.35: the blob's two sides are paired along their whole
    length, the laid-in stretch's with the rest) and the hidden stretch joins them (no
    sample spacing beyond 1.5 times the mean)."""
    from scipy.spatial import cKDTree

    from systems.contour_extractor import centre_line_of

    rgb, depth, ends = cable_images(bar=False)
    memory = extract(rgb, depth, ends, None).memory
    rgb, depth, ends = cable_images(bar=False, shift=4.0)
    truth = centre_line_of(segment(rgb, Segmentation("dark"), ends.reshape(2, 2)), ends, K,
                           polyline=True)[0]
    rgb, depth, ends = cable_images(bar=True, shift=4.0)
    behind = extract(rgb, depth, ends, memory)
    assert behind.status == ExtractionStatus.OK and 0 < behind.hidden_fraction < 0.3
    seen = behind.contour.reshape(K, 2)
    seen = seen[np.isfinite(seen[:, 0])]
    off = cKDTree(truth).query(seen)[0]
    assert off.max() < 1.0 and off.mean() < 0.4
    steps = np.linalg.norm(np.diff(behind.whole.reshape(K, 2), axis=0), axis=1)
    assert steps.max() < 1.5 * steps.mean()


def test_the_extractor_system_remembers_the_cable_in_its_context():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

    system = OccludedOpenContourExtractor(K, DEPTHS, period=1.0)
    simulator = Simulator(system, system.CreateDefaultContext())
    context = simulator.get_context()

    def show(context, bar, size=(640, 480)):
        rgb, depth, ends = cable_images(bar)
        color = ImageRgba8U(640, 480)
        color.mutable_data[:, :, :3], color.mutable_data[:, :, 3] = rgb, 255
        image = ImageDepth32F(*size)
        if size == (640, 480):
            image.mutable_data[:, :, 0] = depth
        system.get_color_image_input_port().FixValue(context, color)
        system.get_depth_image_input_port().FixValue(context, image)
        system.get_end_points_input_port().FixValue(context, ends)

    show(context, bar=False)
    assert system.memory(context) is None
    assert np.all(np.isfinite(system.get_contour_output_port().Eval(context)))
    fresh = context.Clone()
    simulator.AdvanceTo(0.01)  # the tracking update at t = 0: the cable remembered
    assert system.memory(context) is not None and system.memory(fresh) is None
    show(context, bar=True)
    show(fresh, bar=True)
    contour = system.get_contour_output_port().Eval(context)
    assert 0 < np.isnan(contour).sum() < contour.size
    assert system.get_hidden_fraction_output_port().Eval(context)[0] > 0.1
    assert np.all(np.isnan(system.get_contour_output_port().Eval(fresh)))  # no memory: cut
    show(context, bar=True, size=(320, 240))
    with pytest.raises(ValueError, match="one camera's two images"):
        system.get_contour_output_port().Eval(context)


def test_a_cable_tells_occlusions_with_the_mask_extraction_only():
    from diagrams.overrides import Override
    from diagrams.scenario import load_scenario

    with pytest.raises(ValueError, match="extraction mask"):
        load_scenario("cable", [Override.set("sensor.occlusions=depth"),
                                Override.set("sensor.extraction=geodesic")],
                      sensor="rendered")
    scenario = load_scenario("cable", [Override.set("sensor.occlusions=depth")],
                             sensor="rendered")
    assert scenario.sensor.occlusions == "depth"


@pytest.mark.slow
def test_the_rendered_cable_servos_behind_a_bar_that_hides_a_fifth_of_it():
    """The planar cable, the rendered camera, a bar that comes in mid-run over a fifth of
    the target's samples: found hidden within 0.1 of the projection's share, and the
    servo goes on behind it (without the detection the frames are cut in two: lost)."""
    import dataclasses

    from benchmarks.experiments.common import default_scenario
    from benchmarks.experiments.occlusions import bar_for
    from diagrams.run import run
    from diagrams.station import make_station, record_target

    base = default_scenario("cable")
    target = record_target(base, base.target_pose(base.target_offset))
    bar, share = bar_for(make_station(base, tracking=False).camera, target.contour,
                         np.asarray(target.object_points).reshape(-1, 3), 0.2, 1)
    results = {}
    for detect in (True, False):
        settings = ("servo.occlusion=complete", "sensor.occlusions=depth") if detect else ()
        scenario = default_scenario("cable", *settings, "max_iterations=150",
                                    sensor="rendered")
        results[detect] = run(dataclasses.replace(scenario, occluder=bar), seed=0)
    seen = results[True]
    assert seen["status"] in ("converged", "stalled") and results[False]["status"] == "lost"
    occlusion = seen["occlusion"]
    assert abs(occlusion["final_hidden_fraction"] -
               occlusion["final_true_hidden_fraction"]) <= 0.1
    assert share >= 0.2 and occlusion["frames_hidden"] > 20
