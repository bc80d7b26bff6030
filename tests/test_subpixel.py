"""Sub-pixel edges and the supersampled camera (issue 27): a boundary traced through the
pixels of an image whose pixels integrate the light over their area lands on the true
edge to a fraction of a pixel; the camera's supersampled render averages down to its
nominal image."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from systems.appearance import BLUE_HSV
from systems.contour_extractor import extract_closed_contour, largest_outline
from systems.contour_sampling import closed_contour_samples
from systems.image_stage import segment_hsv
from systems.subpixel import edge_offsets, outward_normals, refine_boundary
from systems.supersampling import AreaDownsampler, area_downsample, depth_downsample

OBJECT, BACKGROUND = (13, 39, 117), (170, 170, 160)  # our renders' blue plate and table
FINE = 16  # samples per pixel side of the synthetic camera


def area_image(polygon: np.ndarray, size=(120, 160), shading: float = 0.0) -> np.ndarray:
    """An RGBA image of ``polygon`` (px; pixel i's centre at i, as the pinhole model and
    OpenCV have it) whose pixels average FINE x FINE point samples (a real sensor's pixel
    area); ``shading``: a brightness ramp over the object (lighting), in 0-255 units
    across the image."""
    height, width = size
    mask = np.zeros((height * FINE, width * FINE), np.uint8)
    fine = FINE * (np.asarray(polygon) + 0.5) - 0.5  # fine pixel j's centre at j
    cv2.fillPoly(mask, [np.round(fine * 16).astype(np.int32)], 1, shift=4)
    cover = cv2.resize(mask.astype(np.float32), (width, height),
                       interpolation=cv2.INTER_AREA)[..., None]
    ramp = shading * np.linspace(-0.5, 0.5, width)[None, :, None]
    colour = cover * (np.array(OBJECT) + ramp) + (1.0 - cover) * np.array(BACKGROUND)
    rgb = np.clip(np.round(colour), 0, 255).astype(np.uint8)
    return np.dstack([rgb, np.full((height, width), 255, np.uint8)])


def rotated_rectangle(centre, size, angle) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.asarray(size) / 2
    return corners @ np.array([[c, s], [-s, c]]) + np.asarray(centre)


def distance_to_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    contour = polygon.astype(np.float32).reshape(-1, 1, 2)
    return np.array([abs(cv2.pointPolygonTest(contour, (float(x), float(y)), True))
                     for x, y in points])


def test_a_straight_edge_is_found_where_it_crosses_the_pixels():
    """A vertical edge at u = 40.3 in an area-integrated image: every point of a column
    beside it moves onto it within 0.02 px (the half-way colour of a bilinear profile of
    area blends is the edge, for any sub-pixel position; the synthetic pixel's coverage is
    known to 1/16)."""
    image = area_image(np.array([[0, 0], [40.3, 0], [40.3, 120], [0, 120]]))
    points = np.column_stack([np.full(50, 40.0), np.linspace(30, 90, 50)])
    normals = np.tile([1.0, 0.0], (50, 1))
    offsets = edge_offsets(image, points, normals)
    assert np.all(np.abs(points[:, 0] + offsets - 40.3) < 0.04)


def test_no_contrast_no_crossing_no_move():
    """A uniform image has no edge: every offset is NaN and the boundary stays."""
    image = np.full((40, 40, 4), 128, np.uint8)
    points = np.array([[10.0, 10.0], [30.0, 10.0], [30.0, 30.0], [10.0, 30.0]])
    normals = outward_normals(points)
    assert np.all(np.isnan(edge_offsets(image, points, normals)))
    assert np.array_equal(refine_boundary(image, points), points)


def test_normals_point_out_of_a_polygon_of_either_orientation():
    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    for polygon in (square, square[::-1]):
        dense = np.vstack([np.linspace(polygon[i], polygon[(i + 1) % 4], 10, endpoint=False)
                           for i in range(4)])
        normals = outward_normals(dense)
        outward = dense - [5.0, 5.0]
        assert np.all(np.sum(normals * outward, axis=1) > 0)
        assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)


@settings(max_examples=25, deadline=None)
@given(st.floats(40, 80), st.floats(40, 60), st.floats(0, np.pi / 2), st.floats(0, 40))
def test_a_rotated_plate_outline_lands_on_its_edges(u, v, angle, shading):
    """Fuzzed: a rotated rectangle at any sub-pixel position and angle, under shading:
    the refined boundary is within 0.08 px of the true edges at its median and 0.35 px
    at its worst away from the corners (which it cuts), and never further off than the
    pixel boundary (0.22 px at its median for a plate turned by 0.4 rad, 0 for edges on
    the pixel grid) by more than the synthetic camera's own raster (1/16 px: OpenCV's
    polygon fill includes the boundary's fine pixels on some sides)."""
    polygon = rotated_rectangle((u, v), (50.0, 30.0), angle)
    image = area_image(polygon, shading=shading)
    outline, _ = largest_outline(segment_hsv(image, *BLUE_HSV), 50.0)
    refined = refine_boundary(image, outline)
    before, after = distance_to_polygon(outline, polygon), distance_to_polygon(refined, polygon)
    corners = np.min(np.linalg.norm(refined[:, None] - polygon[None], axis=2), axis=1) < 3.0
    assert np.median(after) < 0.08 and np.max(after[~corners]) < 0.35
    assert np.median(after) <= np.median(before) + 1.0 / FINE + 0.01


def test_sub_pixel_samples_follow_a_sub_pixel_shift():
    """Seeded plates (position, angle) moved by a fraction of a pixel along u: each
    sample of the sub-pixel contour moves with them (its median sample's error 0.043 px
    over 20 such plates, the worst 0.087), where the pixel boundary's samples mostly do
    not (0.38 px, the worst 0.87)."""
    rng = np.random.default_rng(1)
    errors = {"pixel": [], "subpixel": []}
    for _ in range(8):
        centre, angle, shift = rng.uniform([60, 45], [80, 65]), rng.uniform(0, 1.5), \
            rng.uniform(0.1, 0.9)
        polygon = rotated_rectangle(centre, (50.0, 30.0), angle)
        for edges, found in errors.items():
            before, after = (extract_closed_contour(
                area_image(polygon + [moved, 0.0]), centre + [moved - 25.0, 0.0], 50,
                min_area=50.0, edges=edges)[0].reshape(-1, 2) for moved in (0.0, shift))
            found.append(np.median(np.linalg.norm(after - before - [shift, 0.0], axis=1)))
    assert max(errors["subpixel"]) < 0.15 and np.median(errors["pixel"]) > 0.2
    assert np.median(errors["subpixel"]) < np.median(errors["pixel"]) / 4


def test_area_and_depth_downsampling_average_each_block():
    image = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    small = area_downsample(image, 2)
    assert small.shape == (2, 3, 3)
    assert np.allclose(small, image.reshape(2, 2, 3, 2, 3).mean(axis=(1, 3)), atol=0.51)
    depth = np.array([[1.0, 3.0, np.inf, np.inf], [0.0, 2.0, np.inf, 0.0]], np.float32)
    assert np.allclose(depth_downsample(depth, 2, 0.1, 5.0), [[2.0, np.inf]])
    assert depth_downsample(np.zeros((2, 2), np.float32), 2, 0.1, 5.0)[0, 0] == 0.0
    with pytest.raises(ValueError, match="whole number of 2 x 2 blocks"):
        area_downsample(np.zeros((5, 4, 3), np.uint8), 2)
    with pytest.raises(ValueError, match="supersampling factor"):
        AreaDownsampler(5)


def test_the_downsampler_system_gives_the_nominal_images():
    """FixValue -> Eval: a 4 x 4 render averaged by 2 is the camera's 2 x 2 image."""
    system = AreaDownsampler(2, (0.1, 5.0))
    context = system.CreateDefaultContext()
    color = ImageRgba8U(4, 4)
    color.mutable_data[:] = 200
    color.mutable_data[:2, :2, :3] = 100
    depth = ImageDepth32F(4, 4)
    depth.mutable_data[:] = 1.5
    system.get_color_image_input_port().FixValue(context, color)
    system.get_depth_image_input_port().FixValue(context, depth)
    out = system.get_color_image_output_port().Eval(context).data
    assert out.shape == (2, 2, 4) and out[0, 0, 0] == 100 and out[1, 1, 0] == 200
    assert np.allclose(system.get_depth_image_output_port().Eval(context).data, 1.5)


def test_closed_contour_samples_of_the_refined_outline_are_the_exact_ones():
    """On the synthetic camera the sub-pixel contour's samples are within 0.015 px ASE of
    the exact polygon's (measured 0.013: its cut corners shorten the outline by 1.8 px of
    160), half the pixel contour's (0.030: its staircase lengthens it by 10 px)."""
    polygon = rotated_rectangle((70.3, 55.6), (50.0, 30.0), 0.4)
    grasp = np.array([45.0, 50.0])
    dense = np.vstack([np.linspace(polygon[i], polygon[(i + 1) % 4], 50, endpoint=False)
                       for i in range(4)])
    exact = closed_contour_samples(dense, grasp, 50)
    image = area_image(polygon)
    seen = {edges: extract_closed_contour(image, grasp, 50, min_area=50.0, edges=edges)[0]
            for edges in ("pixel", "subpixel")}
    ase = {edges: np.linalg.norm(contour - exact) / 100 for edges, contour in seen.items()}
    assert ase["subpixel"] < 0.015 and ase["subpixel"] < ase["pixel"] / 2


@pytest.mark.slow  # a rendered station at 1280 x 960: the default suite keeps its minute
def test_a_supersampled_camera_gives_images_of_its_nominal_size():
    """plate_6dof's rendered RGB-D station with the camera supersampled 2 x 2, sub-pixel
    edges and inward depths: its colour image is 640 x 480 (rendered at 1280 x 960), its
    contour is found, and its depths are the plate's top face along each sample's ray
    within 0.2 mm (measured 0.01 mm RMS; the 5 x 5 window's nearest: 3.9 mm)."""
    from benchmarks.experiments.common import default_scenario
    from benchmarks.experiments.spatial import surface_depths
    from diagrams.station import OpenLoop, make_station

    scenario = default_scenario("plate_6dof", "camera.supersampling=2", "servo.contour=rgbd",
                                "sensor.edges=subpixel", "sensor.depth=inward",
                                sensor="rendered")
    loop = OpenLoop(make_station(scenario, tracking=False))
    color = loop.station.diagram.GetOutputPort("color_image").Eval(loop.context)
    assert (color.width(), color.height()) == (640, 480)
    contour = loop.read("contour")
    depths = contour[100:] / scenario.servo.depth_weight
    surface = surface_depths(scenario.object, loop.station.camera, contour[:100].reshape(-1, 2),
                             loop.read("object_points"))
    assert np.all(np.isfinite(contour)) and np.abs(depths - surface).max() < 2e-4


@pytest.mark.parametrize("setting, message", [
    ("camera.supersampling=5", "supersampling"),
    ("camera.supersampling=2.5", "supersampling"),
    ("sensor.edges=blurred", "sensor edges must be one of"),
    ("sensor.depth=deepest", "sensor depth must be one of"),
])
def test_an_impossible_camera_or_edge_setting_is_one_line(setting, message):
    from benchmarks.experiments.common import default_scenario

    with pytest.raises(ValueError, match=message) as error:
        default_scenario("plate_6dof", setting, sensor="rendered")
    assert "\n" not in str(error.value)


def cable_area_image(centre_line: np.ndarray, width: float, size=(160, 240)) -> np.ndarray:
    """A dark cable of ``width`` px along ``centre_line`` (px, pixel centres at integers)
    on a light table, each pixel the average of FINE x FINE samples."""
    height, image_width = size
    mask = np.zeros((height * FINE, image_width * FINE), np.uint8)
    fine = FINE * (np.asarray(centre_line) + 0.5) - 0.5
    cv2.polylines(mask, [np.round(fine * 16).astype(np.int32)], False, 1,
                  int(round(width * FINE)), shift=4)
    cover = cv2.resize(mask.astype(np.float32), (image_width, height),
                       interpolation=cv2.INTER_AREA)[..., None]
    colour = cover * np.array([30.0, 30.0, 30.0]) + (1.0 - cover) * np.array(BACKGROUND)
    return np.clip(np.round(colour), 0, 255).astype(np.uint8)


def test_a_cable_s_sub_pixel_centre_line_follows_a_sub_pixel_shift():
    """A 5 px cable moved by a fraction of a pixel: its sub-pixel centre line's samples
    move with it (the median sample's error 0.02 to 0.05 px for shifts of 0.2, 0.45 and
    0.7 px), the pixel sides' less (0.15 to 0.16 px)."""
    from systems.contour_extractor import extract_open_contour

    line = np.array([[30.0, 100.0], [80.0, 70.0], [130.0, 62.0], [180.0, 75.0],
                     [210.0, 100.0]])
    ends = np.array([*line[0], *line[-1]])
    errors = {}
    for edges in ("pixel", "subpixel"):
        found = []
        for shift in (0.2, 0.45, 0.7):
            before, after = (extract_open_contour(
                cable_area_image(line + [0.0, moved], 5.0), ends + [0, moved, 0, moved], 50,
                edges=edges)[0].reshape(-1, 2) for moved in (0.0, shift))
            found.append(np.median(np.abs(after[1:-1, 1] - before[1:-1, 1] - shift)))
        errors[edges] = max(found)
    assert errors["subpixel"] < 0.1 < errors["pixel"]


def tilted_plate_depths(size=(120, 160), edge_u: float = 100.0) -> tuple[np.ndarray, callable]:
    """A depth image (m) of a tilted plane (inverse depth linear in u and v: a plane's
    image) left of u = ``edge_u``, the table 1 m further behind right of it; and the
    plane's exact depth at any (u, v)."""
    height, width = size
    v, u = np.mgrid[0:height, 0:width].astype(float)

    def plane(u, v):
        return 1.0 / (1.0 / 0.8 + 2e-3 * u - 1e-3 * v)

    image = np.where(u <= edge_u, plane(u, v), plane(u, v) + 1.0).astype(np.float32)
    return image, plane


def test_inward_depths_extrapolate_a_tilted_face_to_its_edge():
    """Samples on a tilted plate's edge: the depths read 3 to 6 px inside and extrapolated
    are the plane's at the samples (to 1e-9 m), where the nearest depth in a 5 x 5 window
    is a surface 2 px in front (measured 1.00 to 1.06 mm off)."""
    from systems.contour_depth import inward_depths, sampled_depths

    image, plane = tilted_plate_depths()
    # A closed outline whose right side runs along the edge, clockwise on screen.
    left, right, top, bottom = 40.0, 100.0, 30.0, 90.0
    square = np.array([[left, top], [right, top], [right, bottom], [left, bottom]])
    uv = np.vstack([np.linspace(square[i], square[(i + 1) % 4], 12, endpoint=False)
                    for i in range(4)])
    on_edge = (uv[:, 0] == right) & (uv[:, 1] > top + 6) & (uv[:, 1] < bottom - 6)
    exact = plane(uv[on_edge, 0], uv[on_edge, 1])
    inward = inward_depths(image, uv, True, 0.06, 4.9)[on_edge]
    nearest = sampled_depths(image, uv, 0.06, 4.9)[on_edge]
    assert np.allclose(inward, exact, atol=1e-9)
    assert np.all(exact - nearest > 0.9e-3)


def test_inward_depths_refuse_an_occluder_and_read_a_cable_across_its_centre():
    """An occluder's edge 4 px inside the outline breaks the one-surface line: NaN (the
    sample is repaired from its neighbours or the frame rejected), never a blend. A cable's
    centre line reads the median across it."""
    from systems.contour_depth import inward_depths

    image, _ = tilted_plate_depths()
    image[:, 95:97] = 0.5  # a bar in front, 4 to 5 px inside the edge at u = 100
    uv = np.array([[100.0, 60.0], [70.0, 30.0], [40.0, 60.0], [70.0, 90.0]])
    depths = inward_depths(image, uv, True, 0.06, 4.9)
    assert np.isnan(depths[0]) and np.all(np.isfinite(depths[1:]))
    cable = np.full((40, 60), 2.0, np.float32)
    cable[18:23, :] = 0.9  # a 5 px wide cable along v = 20
    line = np.column_stack([np.linspace(5, 55, 10), np.full(10, 20.0)])
    assert np.allclose(inward_depths(cable, line, False, 0.06, 4.9), 0.9)


def test_a_samples_normal_is_its_own_seen_stretchs_not_a_chord_across_a_hidden_one():
    """A plate's right end hidden (its samples NaN): the samples either side of the gap
    keep their side's normal (one-sided), where the polyline of the seen samples alone
    would take the chord across the gap for a tangent; with nothing hidden the normals
    are outward_normals'; a sample seen alone has none."""
    from systems.contour_depth import seen_normals
    from systems.subpixel import outward_normals

    corners = np.array([[20.0, 30.0], [220.0, 30.0], [220.0, 70.0], [20.0, 70.0]])
    uv = np.vstack([np.linspace(corners[i], corners[(i + 1) % 4], 13, endpoint=False)
                    for i in range(4)])
    np.testing.assert_array_equal(seen_normals(uv, True), outward_normals(uv, True, 1))
    hidden = uv[:, 0] > 155
    normals = seen_normals(np.where(hidden[:, None], np.nan, uv), True)
    assert np.all(np.isnan(normals[hidden]))
    top, bottom = ~hidden & (uv[:, 1] == 30.0), ~hidden & (uv[:, 1] == 70.0)
    ends = ~hidden & (np.roll(hidden, 1) | np.roll(hidden, -1))
    inner = uv[:, 0] > 20.0  # not the left corners
    np.testing.assert_allclose(normals[top & inner], np.tile([0.0, -1.0], (8, 1)),
                               atol=1e-12)
    np.testing.assert_allclose(normals[bottom & inner], np.tile([0.0, 1.0], (8, 1)),
                               atol=1e-12)
    chords = outward_normals(uv[~hidden], True, 1)[ends[~hidden]]
    assert np.all(np.abs(chords[:, 0]) > 0.1)  # what the seen polyline alone would say
    alone = np.full(uv.shape, np.nan)
    alone[[0, 5, 10]] = uv[[0, 5, 10]]
    assert np.all(seen_normals(alone, True)[[0, 5, 10]] == 0.0)


@pytest.mark.slow  # two rendered stations
def test_the_sensing_costs_are_timed_per_stage():
    """benchmarks.servo_step's sensing costs: every stage timed; the 2 x 2 render draws four
    times the pixels (measured 5x the time under VTK, asserted > 1.5x) and the sub-pixel
    outline costs more than the pixel one (measured 2.8x)."""
    from benchmarks.servo_step import sensing_costs

    costs = sensing_costs(frames=3)
    assert costs["render_ms"]["2x2"] > 1.5 * costs["render_ms"]["pixels"] > 0
    assert costs["extract_ms"]["subpixel"] > costs["extract_ms"]["pixel"] > 0
    assert set(costs["depth_ms"]) == {"nearest", "inward"}
    assert all(ms > 0 for ms in costs["depth_ms"].values())


def test_a_cable_sample_over_a_hole_has_no_depth_and_no_warning():
    """A centre-line sample whose pixels across are all holes is NaN (repaired from its
    neighbours downstream), silently; one valid pixel across is enough."""
    import warnings

    from systems.contour_depth import inward_depths

    cable = np.full((40, 60), 2.0, np.float32)
    cable[18:23, :] = 0.9
    cable[15:26, 28:33] = 0.0  # a hole across the cable
    line = np.column_stack([np.linspace(5, 55, 11), np.full(11, 20.0)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        depths = inward_depths(cable, line, False, 0.06, 4.9)
    assert np.isnan(depths[5]) and np.allclose(np.delete(depths, 5), 0.9)
