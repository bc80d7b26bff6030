"""Marker tracker: the end-effector's pixel from a coloured marker (paper Sect. 6.1).

The paper tracks the end-effector in the image with a coloured marker. This stage
segments the marker's colour (HSV, as the contour extractor does), takes the
largest blob (pieces closer than a few pixels, e.g. split by a thin part of the tool
crossing the marker, count as one) and reports its centroid with a status:
OK, or OBJECT_LOST when no blob of at least ``min_area`` pixels is seen (the output
is then NaN, so the extractor reports no contour and the servo holds). The
centroid of the visible marker is the grasp point's pixel when the marker is a
flat disc centred over it and fully visible.
"""

from __future__ import annotations

import cv2
import numpy as np

from systems.appearance import GREEN_HSV
from systems.image_stage import ExtractionStatus, ImageStage, segment_hsv


def locate_marker(rgb: np.ndarray, hsv_low=GREEN_HSV[0], hsv_high=GREEN_HSV[1],
                  min_area: float = 20.0, bridge: int = 6) -> tuple[np.ndarray, ExtractionStatus]:
    """Centroid (u, v) of the marker, and a status.

    Pixels of the marker's colour closer than ``bridge`` pixels belong to one marker
    (a thin part of the tool crossing it splits it into pieces); the marker is the
    group with the most such pixels, its centroid that of those pixels.
    """
    mask = segment_hsv(rgb, hsv_low, hsv_high)
    grouped = cv2.dilate(mask, np.ones((bridge + 1, bridge + 1), np.uint8))
    count, labels = cv2.connectedComponents(grouped, connectivity=8)
    if count < 2:
        return np.full(2, np.nan), ExtractionStatus.OBJECT_LOST
    labels = np.where(mask > 0, labels, 0)
    areas = np.bincount(labels.ravel(), minlength=count)
    areas[0] = 0
    best = int(np.argmax(areas))
    if areas[best] < min_area:
        return np.full(2, np.nan), ExtractionStatus.OBJECT_LOST
    v, u = np.nonzero(labels == best)
    return np.array([u.mean(), v.mean()]), ExtractionStatus.OK


class MarkerTracker(ImageStage):
    """The marker's pixel in a colour image.

    .. pydrake_system::

        name: MarkerTracker
        input_ports:
        - color_image
        output_ports:
        - marker_point
        - status

    ``color_image`` an ``ImageRgba8U``; ``marker_point`` (u, v), NaN unless the
    status (an ``ExtractionStatus`` code) is OK. Stateless: a direct function of
    the image, computed once per image (cache entry).
    """

    def __init__(self, hsv_low=GREEN_HSV[0], hsv_high=GREEN_HSV[1], min_area: float = 20.0):
        super().__init__()
        if not min_area > 0:
            raise ValueError(f"min_area must be > 0 pixels, got {min_area}")
        self._low, self._high, self._min_area = hsv_low, hsv_high, min_area
        self._declare_outputs("marker_point", 2, set())

    def get_marker_point_output_port(self):
        return self._value_port

    def _calc_extraction(self, context, value):
        rgb = self._rgb(context)
        if rgb.size == 0:
            value.set_value((np.full(2, np.nan), ExtractionStatus.OBJECT_LOST))
            return
        value.set_value(locate_marker(rgb, self._low, self._high, self._min_area))
