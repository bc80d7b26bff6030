"""Segmentation modes, the blob through the known ends, and the honest status, on
generated photo-like images (a lighting gradient, a wood-like texture, highlights, a
crossing cable, a dark table edge): offline and licence-clean."""

import cv2
import numpy as np
import pytest

from benchmarks.photo_like import PATH, cable_points, photo
from systems.contour_extractor import OpenContourExtractor, extract_open_contour
from systems.image_stage import ExtractionStatus
from systems.segmentation import Segmentation, component_through

K = 50
ENDS = PATH[[0, -1]].ravel().astype(float)


def distance_to_truth(contour: np.ndarray) -> np.ndarray:
    truth = cable_points()
    return np.min(np.linalg.norm(contour.reshape(-1, 2)[:, None] - truth[None], axis=2), axis=1)


@pytest.mark.parametrize("mode", ["auto", "hsv:0,0,0,180,120,90"])
def test_a_dark_cable_under_real_light_is_found_from_its_ends(mode):
    contour, status, _ = extract_open_contour(photo(), ENDS, K,
                                              segmentation=Segmentation.parse(mode))
    assert status == ExtractionStatus.OK
    assert distance_to_truth(contour).max() < 3.0


def test_the_fixed_dark_threshold_misses_it_and_says_so():
    """The paper-like fixed threshold (V <= 60) sees a lit dark-grey cable only in
    pieces: no single piece reaches both ends, so the status is rejected (not ok)."""
    _, status, _ = extract_open_contour(photo(), ENDS, K, segmentation=Segmentation("dark"))
    assert status in (ExtractionStatus.CONTOUR_REJECTED, ExtractionStatus.OBJECT_LOST)


def test_the_blob_through_the_ends_is_chosen_not_the_largest():
    image = photo(dark_edge=True)
    dark_grey = Segmentation.parse("hsv:0,0,0,180,120,90")
    contour, status, _ = extract_open_contour(image, ENDS, K, segmentation=dark_grey)
    assert status == ExtractionStatus.OK and distance_to_truth(contour).max() < 3.0
    mask = np.zeros((480, 640), np.uint8)
    cv2.circle(mask, (100, 100), 30, 255, -1)
    blob, reached = component_through(mask, ENDS.reshape(2, 2), (10, 10))
    assert blob is None and reached == [0, 0]


def test_a_crossing_cable_is_rejected_never_bridged():
    contour, status, _ = extract_open_contour(photo(crossing=True), ENDS, K,
                                              segmentation=Segmentation("auto"))
    assert status == ExtractionStatus.CONTOUR_REJECTED and np.all(np.isnan(contour))


def test_the_extractor_rejects_a_jump_once_then_follows():
    """A contour 60 px from the previous frame's is implausible: rejected once; the
    next frame compares with it, so an object that really moved is followed."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.sensors import ImageRgba8U

    period = 0.1
    system = OpenContourExtractor(K, period, segmentation=Segmentation("auto"), max_jump=20.0)
    context = system.CreateDefaultContext()

    def frame(image, ends):
        rgba = ImageRgba8U(640, 480)
        rgba.mutable_data[:, :, :3] = image
        rgba.mutable_data[:, :, 3] = 255
        system.get_color_image_input_port().FixValue(context, rgba)
        system.get_end_points_input_port().FixValue(context, ends)
        status = ExtractionStatus(int(system.get_status_output_port().Eval(context)[0]))
        Simulator(system, context).AdvanceTo(context.get_time() + period)  # the tracker
        return status

    assert frame(photo(), ENDS) == ExtractionStatus.OK
    moved, shifted = np.roll(photo(), 60, axis=0), ENDS + [0, 60, 0, 60]
    assert frame(moved, shifted) == ExtractionStatus.CONTOUR_REJECTED
    assert frame(moved, shifted) == ExtractionStatus.OK


def test_segmentation_specs_parse_or_fail_in_one_line():
    assert Segmentation.parse("hsv:170,100,50,10,255,255").low == (170, 100, 50)
    for bad in ("magic", "hsv:1,2,3", "hsv:0,0,0,200,255,255"):
        with pytest.raises(ValueError, match="segmentation must be"):
            Segmentation.parse(bad)


def test_the_real_image_benchmark_reads_the_ariadne_format(tmp_path, capsys):
    """A generated image in the dataset's format (NNNNN.jpg, NNNNN.txt of control points,
    NNNNN_mask_N.png): one record per cable, with its status, distances, crossing, colour."""
    import json

    from benchmarks.real_images import main, render

    _ariadne_dataset(tmp_path / "dataset")
    assert main(["--dataset", str(tmp_path / "dataset"), "--output", str(tmp_path / "out"),
                 "--json", str(tmp_path / "summary.json"), "--quiet"]) == 0
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["summary"] == results["summary"] and "records" not in summary
    table = dict(render(summary))["table"]
    assert "| dark, uncrossed | first frame | 1 | 1 | 0 | 0 | 0 |" in table
    (record,) = results["records"]
    assert record["status"] == "ok" and record["max_px"] < 5.0 and not record["crossed"]
    assert record["color"] == "dark" and record["tracked"]["status"] == "ok"
    assert results["summary"]["uncrossed_dark"]["first_frame"]["ok_within_10px"] == 1
    assert (tmp_path / "out" / "overlays" / "part_00000.png").is_file()
    with pytest.raises(SystemExit) as exit_info:
        main(["--dataset", str(tmp_path / "nothing"), "--quiet"])
    assert exit_info.value.code == 2 and "Ariadne" in capsys.readouterr().err


def _ariadne_dataset(root):
    """One generated image in the dataset's format below ``root``: the photo-like cable,
    its control points and its mask."""
    folder = root / "part"
    folder.mkdir(parents=True)
    cv2.imwrite(str(folder / "00000.jpg"), cv2.cvtColor(photo(), cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, 95])
    control = cable_points(samples=40)  # dense: the spline through them is the polyline
    (folder / "00000.txt").write_text(f"{len(control)} " + " ".join(
        f"{u:.2f} {v:.2f}" for u, v in control) + "\n")
    mask = np.zeros((480, 640), np.uint8)
    cv2.polylines(mask, [np.round(cable_points()).astype(np.int32)], False, 255, 9)
    cv2.imwrite(str(folder / "00000_mask_0.png"), mask)


def test_the_real_image_benchmark_compares_edges_against_a_baseline(tmp_path, capsys):
    """--edges subpixel (the mask method) against a baseline run with the pixels' edges:
    each cable's outcome kept (the checks decide on the segmented pixels), its centre
    line as near the annotated one; a bad --baseline or --edges without the mask method
    is a one-line error, exit 2."""
    import json

    from benchmarks.real_images import main, render

    _ariadne_dataset(tmp_path / "dataset")
    common = ["--dataset", str(tmp_path / "dataset"), "--method", "mask", "--quiet"]
    assert main([*common, "--output", str(tmp_path / "pixel")]) == 0
    baseline = tmp_path / "pixel" / "results.json"
    assert main([*common, "--edges", "subpixel", "--baseline", str(baseline),
                 "--output", str(tmp_path / "sub"), "--json", str(tmp_path / "s.json")]) == 0
    pixel, sub = (json.loads(path.read_text())
                  for path in (baseline, tmp_path / "sub" / "results.json"))
    assert sub["edges"] == "subpixel" and pixel["edges"] == "pixel"
    first = sub["baseline"]["first_frame"]
    assert first["transitions"]["within_to_within"] == 1
    assert sum(first["transitions"].values()) == 1
    (old,), (new,) = pixel["records"], sub["records"]
    assert first["median_mean_change_px"] == pytest.approx(new["mean_px"] - old["mean_px"])
    # A centre line averages its two sides, whose pixel steps largely cancel: the edges
    # move it by hundredths of a pixel (measured: 0.357 -> 0.377 px here).
    assert max(new["mean_px"], old["mean_px"]) < 0.5
    assert abs(new["mean_px"] - old["mean_px"]) < 0.1
    text = dict(render(json.loads((tmp_path / "s.json").read_text())))["baseline"]
    assert "first frame: no cable's outcome changed" in text
    capsys.readouterr()
    for bad in (["--edges", "subpixel", "--method", "geodesic"],
                ["--baseline", str(tmp_path / "dataset" / "part" / "00000.txt")]):
        with pytest.raises(SystemExit) as exit_info:
            main(["--dataset", str(tmp_path / "dataset"), "--quiet", *bad])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and err.count("\n") == 1, err


def test_the_scenario_chooses_the_segmentation(tmp_path):
    """sensor: !Rendered {segmentation: auto} reaches the cable's extractor; a bad one,
    or a non-colour one for a closed contour, is a one-line error."""
    from diagrams.scenario import load_scenario
    from tests.conftest import default_frame, sensed_point_errors

    path = tmp_path / "auto.yaml"
    path.write_text("base: cable\nrobot: !Gantry {}\nsensor: !Rendered {segmentation: auto}\n")
    loop = default_frame(load_scenario(str(path)))
    assert loop.read("contour_status")[0] == ExtractionStatus.OK
    assert sensed_point_errors(loop).mean() < 1.0
    path.write_text("base: cable\nsensor: !Rendered {segmentation: magic}\n")
    with pytest.raises(ValueError, match="segmentation must be"):
        load_scenario(str(path))
    path.write_text("base: box\nsensor: !Rendered {segmentation: auto}\n")
    with pytest.raises(ValueError, match="closed contour is segmented by colour"):
        load_scenario(str(path))


def test_the_geodesic_centre_line_follows_the_cable_through_a_crossing():
    """The cheapest path between the ends on the colour model: ok on the plain photo,
    beside a dark table edge and across a crossing cable (where a mask is cut), within
    the cable's width of its centre line; rejected when a stretch of the cable is hidden
    (the path must cross the table)."""
    from systems.geodesic import geodesic_centre_line

    for image in (photo(), photo(dark_edge=True), photo(crossing=True)):
        contour, status, roi = geodesic_centre_line(image, ENDS, K)
        assert status == ExtractionStatus.OK and distance_to_truth(contour).max() < 8.0
        assert roi[int(PATH[2, 1]), int(PATH[2, 0])] == 255
    hidden = photo()
    hidden[150:260, 230:370] = hidden[20:130, 230:370]  # table pasted over the middle
    contour, status, _ = geodesic_centre_line(hidden, ENDS, K)
    assert status == ExtractionStatus.CONTOUR_REJECTED and np.all(np.isnan(contour))


def test_a_cable_the_colour_model_cannot_tell_from_the_table_is_rejected():
    """A pale cable on the pale table (RGB 180, 160, 125 against 205, 180, 140 with a
    grain of 12): the cheapest path is cheap through the table too and runs more than
    10 px off the cable; its sides are hardly more table-like than its centre line, so it
    is rejected rather than ok. A mid-brown one the model still tells apart stays ok."""
    from systems.geodesic import MIN_SIDE_CONTRAST, geodesic_centre_line, side_contrast

    contour, status, _ = geodesic_centre_line(photo(cable=(180, 160, 125)), ENDS, K)
    assert status == ExtractionStatus.CONTOUR_REJECTED and np.all(np.isnan(contour))
    contour, status, _ = geodesic_centre_line(photo(cable=(150, 130, 105)), ENDS, K)
    assert status == ExtractionStatus.OK and distance_to_truth(contour).max() < 8.0
    p = np.ones((60, 100))
    p[24:36, :] = 0.0
    points = np.column_stack([np.arange(10.0, 90.0, 10.0), np.full(8, 29.5)])
    assert side_contrast(p, points) == pytest.approx(1.0)  # a band on a plain backdrop
    assert side_contrast(np.zeros((60, 100)), points) < MIN_SIDE_CONTRAST  # nothing around


def test_a_cross_section_puts_a_sample_back_in_the_middle_of_the_cable():
    """A band of cable-like pixels, rows 24..35 (edges at 23.5 and 35.5): a point on row 27
    is 2.5 px off its middle (29.5) and the band is 12 px wide (to the 0.5 px sampling);
    a point outside the band has no cross-section; a band wider than the reach is inf."""
    from systems.geodesic import cross_sections

    p = np.ones((60, 100))
    p[24:36, :] = 0.0
    points = np.column_stack([np.arange(10.0, 90.0, 10.0), np.full(8, 27.0)])
    offset, width, normal = cross_sections(p, points)
    assert np.allclose(offset * normal[:, 1], 2.5, atol=0.26)
    assert np.allclose(width, 12.0, atol=0.6)
    assert np.all(cross_sections(p, points + [0, 20])[1] == 0.0)
    p[:, :] = 0.0
    assert np.all(np.isinf(cross_sections(p, points)[1]))


def test_the_geodesic_centre_line_lies_in_the_middle_of_the_cable():
    """Centred along its normals, the path is within a pixel of the true centre line on
    average (the raw cheapest path hugs the inside of bends)."""
    from systems.geodesic import geodesic_centre_line

    for image in (photo(), photo(crossing=True)):
        contour, status, _ = geodesic_centre_line(image, ENDS, K)
        assert status == ExtractionStatus.OK and distance_to_truth(contour).mean() < 1.0
