"""A camera stream as an image source: ``cv2.VideoCapture`` (a device index or a video
file) behind an ``ImageRgba8U`` output, sampled at the servo period."""

import os

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

# FFmpeg's own log lines ("moov atom not found") before our one-line message: silenced
# (read when OpenCV's FFmpeg backend starts, on the first capture).
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")


def to_rgba_image(rgb: np.ndarray) -> ImageRgba8U:
    image = ImageRgba8U(rgb.shape[1], rgb.shape[0])
    image.mutable_data[:, :, :3] = rgb
    image.mutable_data[:, :, 3] = 255
    return image


class VideoImageSource(LeafSystem):
    """The newest frame of a video stream, every ``period``.

    .. pydrake_system::

        name: VideoImageSource
        output_ports:
        - color_image
        - end_of_stream

    ``source``: a video file's path, or a device index (an int, or a string of digits).
    A file is read at the frame of the sampling instant (frame = round(t x its fps)):
    frames between two samples are dropped, never queued, so the servo never lags the
    video. A device is drained to its newest frame at each sample. The frame is abstract
    state, grabbed just before t = i x period (the first at construction, for t = 0), so
    outputs are constant between samples;
    ``end_of_stream`` is 1 once the stream has no frame for a sample (the last frame is
    kept). Raises ValueError (one line) when the stream cannot be opened or read.
    """

    def __init__(self, source, period: float):
        super().__init__()
        self._device = isinstance(source, int) or str(source).isdigit()
        self._capture = cv2.VideoCapture(int(source) if self._device else str(source))
        if not self._capture.isOpened():
            raise ValueError(f"cannot open the video stream {source!r}")
        ok, first = self._capture.read()
        if not ok:
            raise ValueError(f"the video stream {source!r} has no frame")
        self._fps = self._capture.get(cv2.CAP_PROP_FPS) or 1.0 / period
        self.size = (first.shape[1], first.shape[0])
        rgb = cv2.cvtColor(first, cv2.COLOR_BGR2RGB)
        self._frame_state = self.DeclareAbstractState(AbstractValue.Make(to_rgba_image(rgb)))
        self._end_state = self.DeclareDiscreteState([0.0])
        # Grab each frame just before the sampling instant it is for, so that everything
        # that reads the image at t_i (the servo's samples, loggers) sees frame i.
        self._lead = min(1e-3, 0.1 * period)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, period - self._lead, self._grab)
        self._image_port = self.DeclareStateOutputPort("color_image", self._frame_state)
        self._end_port = self.DeclareStateOutputPort("end_of_stream", self._end_state)

    @property
    def fps(self) -> float:
        return float(self._fps)

    @property
    def frame_count(self) -> int | None:
        """Frames in a video file (None for a device)."""
        count = int(self._capture.get(cv2.CAP_PROP_FRAME_COUNT))
        return None if self._device or count <= 0 else count

    def get_color_image_output_port(self):
        return self._image_port

    def get_end_of_stream_output_port(self):
        return self._end_port

    def _read(self, time: float):
        if self._device:
            while self._capture.grab():  # drop what queued up: keep the newest
                if self._capture.get(cv2.CAP_PROP_BUFFERSIZE) <= 1:
                    break
            return self._capture.retrieve()
        self._capture.set(cv2.CAP_PROP_POS_FRAMES, int(round(time * self._fps)))
        return self._capture.read()

    def _grab(self, context, state):
        ok, frame = self._read(context.get_time() + self._lead)
        if not ok:
            state.get_mutable_discrete_state(self._end_state).SetFromVector([1.0])
            return
        state.get_mutable_abstract_state(int(self._frame_state)).set_value(
            to_rgba_image(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)))
