"""Run the contour extraction on a recording, before putting a robot behind it.

    python -m diagrams.track --video FILE|DEVICE --scenario NAME [--ends U1 V1 U2 V2]
        [--segmentation dark|bright|auto|hsv:H1,S1,V1,H2,S2,V2] [--frames N] --output DIR

The scenario says what is tracked (an open contour, a cable: ``--ends`` are its two
known ends; a closed one: the first pair is the grasp point) and K. The video (any
frame size), or a camera device (``--video 0``: its index, read live and drained to the
newest frame; ``--frames`` of them), is read by ``systems.video_source.VideoImageSource``
at the servo period and extracted by the scenario's extractor, the station's very stages,
in a Drake simulation. Writes ``DIR/frames.json`` (one record per frame: ``frame``,
``status``, ``contour`` as [u1, v1, ..., uK, vK] or null) and, for a file,
``DIR/frames/frame_NNNNN.png`` (the frame with the contour: green when ok; the known points
in yellow).
"""

import sys
from pathlib import Path

import cv2
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from diagrams.cli import (
    OneLineErrorParser,
    add_scenario_arguments,
    count,
    description,
    path_text,
    print_check,
    scenario_overrides,
    writable_directory,
)
from diagrams.results import write_json_atomically
from diagrams.scenario import load_scenario
from systems.appearance import BLUE_HSV
from systems.contour_extractor import (
    EXTRACTION_METHODS,
    ContourExtractor,
    OpenContourExtractor,
)
from systems.image_stage import ExtractionStatus
from systems.segmentation import Segmentation
from systems.video_source import VideoImageSource

#: Frames tracked from a camera device (a stream has no end) unless --frames says.
DEVICE_FRAMES = 300


def track(video, scenario, ends: np.ndarray, segmentation: Segmentation | None,
          end_tolerance: float, method: str = "mask", max_frames: int | None = None
          ) -> list[dict]:
    """Per-frame records of the extraction on ``video`` (a file's path, or a device index)
    for its frames, at most ``max_frames`` (a device: that many, 300 if None)."""
    K, period = scenario.servo.num_samples, scenario.servo.period
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("video", VideoImageSource(str(video), period))
    width, height = source.size
    if np.any(ends < 0) or np.any(ends.reshape(-1, 2) >= [width, height]):
        raise ValueError(f"--ends {ends.tolist()} lie outside the {width}x{height} frames")
    known = builder.AddNamedSystem("known_points", ConstantVectorSource(ends))
    if scenario.object.closed_contour:
        if segmentation is not None and segmentation.mode != "hsv":
            raise ValueError("a closed contour is segmented by colour: --segmentation hsv:...")
        low, high = (segmentation.low, segmentation.high) if segmentation else BLUE_HSV
        extractor = builder.AddNamedSystem("extractor", ContourExtractor(K, low, high))
        builder.Connect(known.get_output_port(), extractor.get_grasp_point_input_port())
    else:
        extractor = builder.AddNamedSystem("extractor", OpenContourExtractor(
            K, period, segmentation or Segmentation("dark"),
            end_tolerance=(end_tolerance, end_tolerance), method=method))
        builder.Connect(known.get_output_port(), extractor.get_end_points_input_port())
    builder.Connect(source.get_color_image_output_port(), extractor.get_color_image_input_port())
    contours = LogVectorOutput(extractor.get_contour_output_port(), builder, period)
    statuses = LogVectorOutput(extractor.get_status_output_port(), builder, period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    end_port = source.get_end_of_stream_output_port()

    def monitor(root):
        if end_port.Eval(source.GetMyContextFromRoot(root))[0] > 0.5:
            return EventStatus.ReachedTermination(source, "end of stream")
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    frames = source.frame_count or DEVICE_FRAMES
    if max_frames is not None:
        frames = min(frames, max_frames)
    simulator.AdvanceTo(frames / source.fps + period)
    root = simulator.get_context()
    contour_log = contours.FindLog(root).data().T
    status_log = statuses.FindLog(root).data().T[:, 0]
    records = []  # one per sample; past the last frame the stream has ended
    for i, (contour, status) in enumerate(zip(contour_log, status_log, strict=True)):
        if i >= frames:
            break
        status = ExtractionStatus(int(status))
        records.append({"frame": i, "status": status.name.lower(),
                        "contour": contour.tolist() if status == ExtractionStatus.OK
                        else None})
    return records


def annotate(video: Path, records: list[dict], ends: np.ndarray, closed: bool,
             directory: Path, period: float) -> None:
    capture = cv2.VideoCapture(str(video))
    fps = capture.get(cv2.CAP_PROP_FPS) or 1.0 / period
    directory.mkdir(parents=True, exist_ok=True)
    for record in records:
        capture.set(cv2.CAP_PROP_POS_FRAMES, int(round(record["frame"] * period * fps)))
        ok, frame = capture.read()
        if not ok:
            break
        if record["contour"] is not None:
            points = np.round(np.reshape(record["contour"], (-1, 2))).astype(np.int32)
            cv2.polylines(frame, [points], closed, (0, 200, 0), 1, cv2.LINE_AA)
        for u, v in ends.reshape(-1, 2):
            cv2.circle(frame, (int(u), int(v)), 5, (0, 220, 255), 1)
        cv2.putText(frame, f"{record['frame']} {record['status']}", (10, 24),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.6, (20, 20, 20), 1, cv2.LINE_AA)
        cv2.imwrite(str(directory / f"frame_{record['frame']:05d}.png"), frame)


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m diagrams.track",
                                description=description(__doc__))
    parser.add_argument("--video", required=True, metavar="FILE|DEVICE",
                        help="a video file, or a camera device's index (0, 1, ...: read live)")
    parser.add_argument("--frames", type=count(1), default=None, metavar="N",
                        help=f"frames to track (default: the whole file; a device: "
                             f"{DEVICE_FRAMES})")
    parser.add_argument("--scenario", default="cable", help="what is tracked (default cable)")
    parser.add_argument("--ends", type=float, nargs="+", default=None,
                        metavar="U V", help="the known pixels: a cable's two ends (U1 V1 U2 "
                                            "V2), a closed contour's grasp point (U V)")
    parser.add_argument("--segmentation", default=None,
                        help="dark | bright | auto | hsv:H1,S1,V1,H2,S2,V2 (default: the "
                             "renders' dark cable or blue plate)")
    parser.add_argument("--extraction", choices=EXTRACTION_METHODS, default="mask",
                        help="a cable's centre line from the segmented blob (mask) or as the "
                             "cheapest path between its ends (geodesic)")
    parser.add_argument("--end-tolerance", type=float, default=15.0, metavar="PX",
                        help="how far a known end may lie from the segmented cable (a "
                             "gripper or a connector hides it; default 15)")
    parser.add_argument("--output", type=path_text, required=True, metavar="DIR",
                        help="where frames.json and (for a file) the annotated "
                             "frames/frame_NNNNN.png go")
    add_scenario_arguments(parser, servo=False)  # it tracks: no servo to profile
    args = parser.parse_args(argv)
    device = args.video.isdigit()
    try:
        scenario = load_scenario(args.scenario, scenario_overrides(args))
        needed = 2 if scenario.object.closed_contour else 4
        if args.ends is None or len(args.ends) != needed or not np.all(np.isfinite(args.ends)):
            raise ValueError(f"--ends needs {needed} finite pixel coordinates for "
                             f"{scenario.name} ({'grasp point' if needed == 2 else 'two ends'})")
        if not device and not Path(args.video).is_file():
            raise ValueError(f"--video {args.video}: no such file (a device is its index)")
        segmentation = None if args.segmentation is None else \
            Segmentation.parse(args.segmentation)
        ends = np.asarray(args.ends, dtype=float)
        writable_directory(args.output, "--output")
        if not args.end_tolerance > 0:
            raise ValueError("--end-tolerance must be > 0 px")
        if args.check:
            print_check(scenario)
            return 0
        video = int(args.video) if device else Path(args.video)
        records = track(video, scenario, ends, segmentation, args.end_tolerance,
                        args.extraction, args.frames)
    except (ValueError, FileNotFoundError, OSError) as error:
        parser.error(" ".join(str(error).split()))
    write_json_atomically(args.output / "frames.json", {"video": str(args.video),
                                                        "frames": records})
    if not device:  # a device's frames are gone: only a file is read again
        annotate(Path(args.video), records, ends, scenario.object.closed_contour,
                 args.output / "frames", scenario.servo.period)
    ok = sum(record["status"] == "ok" for record in records)
    print(f"{len(records)} frames, {ok} ok -> {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
