"""LCM messages are input like any other: decoded and checked here before Drake's systems
see them.

Anyone on the default multicast network can publish on a channel, and Drake's C++
subscribers and receivers assert (ending the process) on a few garbage bytes, a status of 6
joints or NaN positions. ``LcmMessageGuard`` subscribes to the raw bytes itself, decodes
them with the message's Python class, checks the fields (``check_status``,
``check_image``: counts, sizes, formats, finite and in-limit values, timestamps that
advance; an image's inflated size bounded before it is inflated, a depth image's values
checked) and passes on only a valid message, as the C++ message type the downstream
systems take; a bad one is dropped and counted by reason, the last valid one held.
``ReadyGate`` withholds the station's contour (NaN) until the robot's first valid status.
"""

from __future__ import annotations

import zlib

import numpy as np
from drake import lcmt_iiwa_status, lcmt_image, lcmt_image_array
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.lcm import _Serializer_

#: Why a message was dropped (the order of the ``dropped`` output).
REASONS = ("undecodable", "malformed", "not_finite", "out_of_limits", "stale")
MAX_IMAGE_SIDE = 8192
#: A depth image's pixels (m): a valid one is finite and in (0, MAX_DEPTH]; a real camera
#: leaves holes (0, inf: no return), but an image of fewer than MIN_VALID_DEPTH valid
#: pixels, or with any negative or absurd one (garbage), is refused.
MAX_DEPTH = 100.0
MIN_VALID_DEPTH = 0.5


def check_status(message: lcmt_iiwa_status, num_joints: int, lower: np.ndarray,
                 upper: np.ndarray, margin: float = 0.1) -> str | None:
    """Why an ``lcmt_iiwa_status`` cannot be used (a ``REASONS`` entry), or None."""
    arrays = (message.joint_position_measured, message.joint_position_commanded,
              message.joint_velocity_estimated)
    if message.num_joints != num_joints or any(len(a) != num_joints for a in arrays):
        return "malformed"
    if not all(np.all(np.isfinite(a)) for a in arrays):
        return "not_finite"
    q = np.asarray(message.joint_position_measured)
    if np.any(q < lower - margin) or np.any(q > upper + margin):
        return "out_of_limits"
    return None


def image_pixels(image: lcmt_image, channel_type: int, bytes_per_pixel: int
                 ) -> tuple[bytes | None, str | None]:
    """One ``lcmt_image``'s pixel bytes as ``channel_type`` pixels of ``bytes_per_pixel``
    bytes, and None; or None and why it cannot be decoded. Rows must be tight (a row
    stride of width x bytes per pixel: Drake's decoder makes an empty image of padded
    ones), the data the size it says, and a zlib image is inflated to at most the bytes
    its size needs (a small message that inflates to gigabytes is refused after that
    many, not decoded whole)."""
    if not (1 <= image.width <= MAX_IMAGE_SIDE and 1 <= image.height <= MAX_IMAGE_SIDE):
        return None, "out_of_limits"
    expected = image.height * bytes_per_pixel * image.width
    if image.channel_type != channel_type or \
            image.row_stride != bytes_per_pixel * image.width or image.size != len(image.data):
        return None, "malformed"
    data = image.data
    if image.compression_method == lcmt_image.COMPRESSION_METHOD_ZLIB:
        inflater = zlib.decompressobj()
        try:
            data = inflater.decompress(image.data, expected + 1)
        except zlib.error:
            return None, "malformed"
        if inflater.unconsumed_tail or not inflater.eof:
            return None, "malformed"  # more than the image, or cut short
    elif image.compression_method != lcmt_image.COMPRESSION_METHOD_NOT_COMPRESSED:
        return None, "malformed"
    if len(data) != expected:
        return None, "malformed"
    return data, None


def depth_problem(depths: np.ndarray) -> str | None:
    """Why a depth image (m) cannot be used: mostly not finite, or garbage (negative or
    absurd values, or mostly holes), or None."""
    finite = np.isfinite(depths)
    if np.count_nonzero(finite) < MIN_VALID_DEPTH * depths.size:
        return "not_finite"
    valid = finite & (depths > 0) & (depths <= MAX_DEPTH)
    if np.any(depths[finite] < 0) or np.any(depths[finite] > MAX_DEPTH) or \
            np.count_nonzero(valid) < MIN_VALID_DEPTH * depths.size:
        return "out_of_limits"
    return None


def check_image(message: lcmt_image_array, depth: bool = False) -> str | None:
    """Why an ``lcmt_image_array`` cannot be used (its first image: RGBA bytes, of a
    size its data holds; with ``depth``, also a zlib-compressed 32-bit float depth image
    of the same size, in metres), or None."""
    if message.num_images < 1 or len(message.images) != message.num_images:
        return "malformed"
    color: lcmt_image = message.images[0]
    if color.pixel_format != lcmt_image.PIXEL_FORMAT_RGBA:
        return "malformed"
    _, problem = image_pixels(color, lcmt_image.CHANNEL_TYPE_UINT8, 4)
    if problem is not None or not depth:
        return problem
    depths = [image for image in message.images[1:]
              if image.pixel_format == lcmt_image.PIXEL_FORMAT_DEPTH]
    # zlib only: Drake's LcmImageArrayToImages (1.51) copies width x height bytes of an
    # uncompressed image, a quarter of a 32-bit one (the rest of the depths read 0).
    if len(depths) != 1 or (depths[0].width, depths[0].height) != (color.width, color.height) \
            or depths[0].compression_method != lcmt_image.COMPRESSION_METHOD_ZLIB:
        return "malformed"
    data, problem = image_pixels(depths[0], lcmt_image.CHANNEL_TYPE_FLOAT32, 4)
    return problem if problem is not None else depth_problem(np.frombuffer(data, "<f4"))


def _utime(message) -> int:
    return int(message.header.utime) if hasattr(message, "header") else int(message.utime)


class LcmMessageGuard(LeafSystem):
    """The last valid message of an LCM channel, checked by ``check``.

    .. pydrake_system::

        name: LcmMessageGuard
        output_ports:
        - message
        - received
        - dropped

    ``message``: the last valid message as the C++ type (the default message before any);
    ``received``: valid messages so far; ``dropped``: bad ones per ``REASONS``. Messages
    are taken from the subscription at every step (the station's ``LcmInterfaceSystem``
    pumps the bus) in arrival order; one whose time stamp does not advance is ``stale``.
    The Context holds the last valid message's bytes, its time stamp and the counts.
    """

    def __init__(self, lcm, channel: str, message_type, check):
        super().__init__()
        self._type, self._check = message_type, check
        self._serializer = _Serializer_[message_type]()
        self._inbox: list[bytes] = []  # what the subscription brought since the last step
        lcm.Subscribe(channel, self._inbox.append)
        self._bytes_index = self.DeclareAbstractState(AbstractValue.Make(b""))
        self._utime_index = self.DeclareDiscreteState([-np.inf])
        self._counts_index = self.DeclareDiscreteState(1 + len(REASONS))
        self.DeclarePerStepUnrestrictedUpdateEvent(self._take)
        self._message_port = self.DeclareAbstractOutputPort(
            "message", self._serializer.CreateDefaultValue, self._calc_message,
            {self.abstract_state_ticket(self._bytes_index)})
        counts = {self.discrete_state_ticket(self._counts_index)}
        self._received_port = self.DeclareVectorOutputPort(
            "received", 1, lambda context, out: out.SetFromVector(self._counts(context)[:1]),
            counts)
        self._dropped_port = self.DeclareVectorOutputPort(
            "dropped", len(REASONS),
            lambda context, out: out.SetFromVector(self._counts(context)[1:]), counts)

    def get_message_output_port(self):
        return self._message_port

    def get_received_output_port(self):
        return self._received_port

    def get_dropped_output_port(self):
        return self._dropped_port

    def _counts(self, context) -> np.ndarray:
        return context.get_discrete_state(self._counts_index).get_value()

    def _take(self, context, state):
        if not self._inbox:
            return
        arrived, self._inbox[:] = list(self._inbox), []
        counts = self._counts(context).copy()
        utime = context.get_discrete_state(self._utime_index).get_value()[0]
        valid = None
        for data in arrived:
            try:
                message = self._type.decode(data)
                reason = self._check(message)
            except Exception:  # noqa: BLE001 (any decoding failure: garbage bytes)
                reason = "undecodable"
            if reason is None and not _utime(message) > utime:
                reason = "stale"
            if reason is None:
                valid, utime = data, _utime(message)
                counts[0] += 1
            else:
                counts[1 + REASONS.index(reason)] += 1
        state.get_mutable_discrete_state(self._counts_index).SetFromVector(counts)
        if valid is not None:
            state.get_mutable_discrete_state(self._utime_index).SetFromVector([utime])
            state.get_mutable_abstract_state(int(self._bytes_index)).set_value(valid)

    def _calc_message(self, context, value):
        data = context.get_abstract_state(int(self._bytes_index)).get_value()
        if data:
            self._serializer.Deserialize(data, value)


class ReadyGate(LeafSystem):
    """``value`` passed on once ``ready`` (> 0), NaN before.

    .. pydrake_system::

        name: ReadyGate
        input_ports:
        - value
        - ready
        output_ports:
        - value
    """

    def __init__(self, size: int):
        super().__init__()
        self._value = self.DeclareVectorInputPort("value", size)
        self._ready = self.DeclareVectorInputPort("ready", 1)
        self.DeclareVectorOutputPort("value", size, self._calc,
                                     {self._value.ticket(), self._ready.ticket()})

    def _calc(self, context, output: BasicVector):
        if self._ready.Eval(context)[0] > 0:
            output.SetFromVector(self._value.Eval(context))
        else:
            output.SetFromVector(np.full(output.size(), np.nan))
