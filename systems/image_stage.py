"""What the image stages share (the contour extractors, the marker tracker): the
``color_image`` input, a status of what was found, and HSV segmentation.
"""

import enum

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from systems._framework import object_cache_producer
from systems.segmentation import as_rgb


class ExtractionStatus(enum.IntEnum):
    OK = 0
    OBJECT_LOST = 1
    CONTOUR_REJECTED = 2


def segment_hsv(rgb: np.ndarray, low, high) -> np.ndarray:
    """Binary mask (uint8, 0 / 255) of the pixels whose HSV value lies in [low, high],
    Gaussian-blurred (size 3) and re-thresholded, as the paper's pipeline does."""
    hsv = cv2.cvtColor(as_rgb(rgb), cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, np.array(low, np.uint8), np.array(high, np.uint8))
    blurred = cv2.GaussianBlur(mask, (3, 3), 0)
    return np.where(blurred >= 128, 255, 0).astype(np.uint8)


class ImageStage(LeafSystem):
    """What the image stages share (both extractors, the marker tracker): the
    ``color_image`` input, and a vector output plus a ``status`` output, both read
    from one (value, ExtractionStatus) pair computed once per image by
    ``_calc_extraction`` into a cache entry."""

    def __init__(self):
        super().__init__()
        self._image_port = self.DeclareAbstractInputPort(
            "color_image", AbstractValue.Make(ImageRgba8U()))

    def _declare_outputs(self, name: str, size: int, prerequisites: set) -> None:
        self._cache = self.DeclareCacheEntry(
            name, object_cache_producer(self._calc_extraction),
            prerequisites | {self._image_port.ticket()})
        self._value_port = self.DeclareVectorOutputPort(
            name, size, lambda context, out: out.SetFromVector(self._cache.Eval(context)[0]),
            {self._cache.ticket()})
        self._status_port = self.DeclareVectorOutputPort(
            "status", 1,
            lambda context, out: out.SetFromVector([float(self._cache.Eval(context)[1])]),
            {self._cache.ticket()})

    def get_color_image_input_port(self):
        return self._image_port

    def get_status_output_port(self):
        return self._status_port

    def _rgb(self, context) -> np.ndarray:
        return np.asarray(self._image_port.Eval(context).data)

    def _calc_extraction(self, context, value):
        raise NotImplementedError
