"""Camera streams: the video image source and the track script, on a short video
written from our rendered sensor."""

import json

import cv2
import numpy as np
import pytest

from diagrams.scenario import load_scenario
from diagrams.station import OpenLoop, make_station
from diagrams.track import main
from systems.video_source import VideoImageSource


@pytest.fixture(scope="module")
def cable_video(tmp_path_factory):
    """12 frames of the rendered cable (gantry) moving, at 30 fps, as MJPG; and the true
    contours and the two known ends."""
    scenario = load_scenario("cable", robot="gantry", sensor="rendered")
    loop = OpenLoop(make_station(scenario))
    loop.move_to(scenario.initial_pose_array(), 0.3)  # the held tip settles first
    sensor = loop.station.diagram.GetSubsystemByName("contour_sensor")
    ends = sensor.get_end_points_output_port().Eval(sensor.GetMyContextFromRoot(loop.context))
    path = tmp_path_factory.mktemp("video") / "cable.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
    truths = []
    for j in range(12):  # the clamp's end fixed, the gripper's turning (its tip stays)
        loop.move_to(scenario.initial_pose_array() + j * np.array([0.0, 0.0, 0.02]),
                     1.0 / 30.0)
        image = np.asarray(loop.station.diagram.GetOutputPort("color_image").Eval(
            loop.context).data)[:, :, :3]
        writer.write(cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR))
        truths.append(loop.read("true_contour"))
        del j
    writer.release()
    return path, np.array(truths), ends


def tracked_errors(cable_video, out, *options) -> np.ndarray:
    """Run the track script on the video; every frame must be ok; per-sample errors."""
    path, truths, ends = cable_video
    assert main(["--video", str(path), "--scenario", "cable", "--ends", *map(str, ends),
                 *options, "--output", str(out)]) == 0
    frames = json.loads((out / "frames.json").read_text())["frames"]
    assert [f["frame"] for f in frames] == list(range(len(truths)))
    assert all(f["status"] == "ok" for f in frames)
    return np.linalg.norm((np.array([f["contour"] for f in frames]) - truths)
                          .reshape(len(truths), -1, 2), axis=2)


def test_the_track_script_extracts_every_frame_of_a_recording(cable_video, tmp_path):
    # MJPG blurs the 7 px cable: the fixed dark threshold breaks it on some frames (as
    # on photographs); the colour model learnt at the ends does not.
    error = tracked_errors(cable_video, tmp_path / "track", "--segmentation", "auto")
    assert error.mean() < 1.5  # the rendered sensor's own accuracy, through MJPG
    assert len(list((tmp_path / "track" / "frames").glob("frame_*.png"))) == 12


def test_the_video_source_drops_frames_and_reports_the_end(cable_video):
    from pydrake.systems.analysis import Simulator

    path, _, _ = cable_video
    source = VideoImageSource(str(path), 0.1)  # 10 Hz of a 30 fps video: every third
    assert source.frame_count == 12 and source.fps == pytest.approx(30.0)
    simulator = Simulator(source)
    simulator.AdvanceTo(0.35)
    context = simulator.get_context()
    assert source.get_end_of_stream_output_port().Eval(context)[0] == 0
    simulator.AdvanceTo(0.42)  # t = 0.4 s is frame 12: past the last one
    assert source.get_end_of_stream_output_port().Eval(simulator.get_context())[0] == 1
    with pytest.raises(ValueError, match="cannot open"):
        VideoImageSource("/no/such/video.avi", 0.1)


@pytest.mark.parametrize("argv, message", [
    (["--video", "/no/such.avi", "--ends", "1", "2", "3", "4"], "no such file"),
    (["--video", "X", "--ends", "1", "2"], "--ends needs 4"),
    (["--video", "X", "--ends", "1", "2", "3", "4", "--segmentation", "magic"],
     "segmentation must be"),
])
def test_bad_input_is_one_line(tmp_path, capsys, argv, message):
    video = tmp_path / "x.avi"
    video.write_bytes(b"")
    argv = [str(video) if a == "X" else a for a in argv]
    with pytest.raises(SystemExit) as exit_info:
        main(argv + ["--output", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_the_geodesic_extraction_tracks_the_recording_too(cable_video, tmp_path):
    error = tracked_errors(cable_video, tmp_path / "geodesic", "--extraction", "geodesic")
    assert error.max() < 6.0  # the path may hug the inside of a bend, within the cable
