"""Contour extractor: image -> ordered contour (paper Sect. 6.1, closed contours).

The closed-contour pipeline of the paper: HSV segmentation of the uniformly
coloured object, Gaussian blur of size 3, ``cv2.findContours``, then the shared
image-space sampling (``systems.contour_sampling``): Algorithm 2 to exactly K
points, clockwise from the ray grasp point -> centroid. The grasp point pixel is
an input (the paper tracks the end-effector with a marker).

Beside the contour it reports a status: OK, OBJECT_LOST (no blob of the object's
colour, or too small), or CONTOUR_REJECTED (the blob touches the image border,
i.e. the object is leaving the field of view, so its outline is not its contour).
When the status is not OK the contour output is NaN: the servo must not use it.
"""

import enum

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from systems._framework import object_cache_producer
from systems.contour_sampling import closed_contour_samples, signed_area


class ExtractionStatus(enum.IntEnum):
    OK = 0
    OBJECT_LOST = 1
    CONTOUR_REJECTED = 2


#: HSV range (OpenCV: H in [0, 180), S and V in [0, 256)) of the blue objects.
BLUE_HSV = ((100, 120, 60), (130, 255, 255))


def segment_hsv(rgb: np.ndarray, low, high) -> np.ndarray:
    """Binary mask (uint8, 0 / 255) of the pixels whose HSV value lies in [low, high],
    Gaussian-blurred (size 3) and re-thresholded, as the paper's pipeline does."""
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb[:, :, :3]), cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, np.array(low, np.uint8), np.array(high, np.uint8))
    blurred = cv2.GaussianBlur(mask, (3, 3), 0)
    return np.where(blurred >= 128, 255, 0).astype(np.uint8)


def largest_outline(mask: np.ndarray, min_area: float) -> tuple[np.ndarray | None,
                                                                ExtractionStatus]:
    """The outer boundary (N, 2) of the largest blob, in pixel coordinates, and a status.

    The boundary runs through the centres of the blob's border pixels; it is moved
    half a pixel outwards (along the polygon's normals) so that it lies on the
    object's edge, where the projected (exact) outline is.
    """
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None, ExtractionStatus.OBJECT_LOST
    largest = max(contours, key=cv2.contourArea)
    if cv2.contourArea(largest) < min_area:
        return None, ExtractionStatus.OBJECT_LOST
    points = largest[:, 0, :].astype(float)
    h, w = mask.shape
    if (points[:, 0].min() <= 0 or points[:, 1].min() <= 0 or points[:, 0].max() >= w - 1
            or points[:, 1].max() >= h - 1):
        return None, ExtractionStatus.CONTOUR_REJECTED
    return offset_outline(points, 0.5), ExtractionStatus.OK


def offset_outline(points: np.ndarray, distance: float) -> np.ndarray:
    """Move each vertex of a closed polygon ``distance`` along its outward normal."""
    tangent = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    # Outward: for a positive shoelace area (clockwise on screen), (t_v, -t_u) points out.
    sign = 1.0 if signed_area(points) > 0 else -1.0
    return points + sign * distance * normal


def extract_closed_contour(rgb: np.ndarray, grasp_point: np.ndarray, num_samples: int,
                           hsv_low=BLUE_HSV[0], hsv_high=BLUE_HSV[1],
                           min_area: float = 200.0) -> tuple[np.ndarray, ExtractionStatus]:
    """The contour vector c (2K,) of the object in an RGB(A) image, and a status."""
    outline, status = largest_outline(segment_hsv(rgb, hsv_low, hsv_high), min_area)
    if status != ExtractionStatus.OK or not np.all(np.isfinite(grasp_point)):
        lost = ExtractionStatus.OBJECT_LOST if status == ExtractionStatus.OK else status
        return np.full(2 * num_samples, np.nan), lost
    return closed_contour_samples(outline, grasp_point, num_samples), status


class ContourExtractor(LeafSystem):
    """Closed-contour extraction from a colour image.

    .. pydrake_system::

        name: ContourExtractor
        input_ports:
        - color_image
        - grasp_point
        output_ports:
        - contour
        - status

    ``color_image`` is an ``ImageRgba8U`` (e.g. ``RgbdSensor``'s color port);
    ``grasp_point`` the end-effector's pixel. ``contour`` is the 2K vector
    [u_1, v_1, ...] (NaN unless the status is OK); ``status`` an
    ``ExtractionStatus`` code.
    """

    def __init__(self, num_samples: int = 50, hsv_low=BLUE_HSV[0], hsv_high=BLUE_HSV[1],
                 min_area: float = 200.0):
        super().__init__()
        self._K, self._low, self._high, self._min_area = num_samples, hsv_low, hsv_high, \
            min_area
        self._image_port = self.DeclareAbstractInputPort(
            "color_image", AbstractValue.Make(ImageRgba8U()))
        self._grasp_port = self.DeclareVectorInputPort("grasp_point", 2)
        tickets = {self._image_port.ticket(), self._grasp_port.ticket()}
        self._cache = self.DeclareCacheEntry(
            "extraction", object_cache_producer(self._calc_extraction), tickets)
        self._contour_port = self.DeclareVectorOutputPort(
            "contour", 2 * num_samples,
            lambda context, out: out.SetFromVector(self._cache.Eval(context)[0]),
            {self._cache.ticket()})
        self._status_port = self.DeclareVectorOutputPort(
            "status", 1,
            lambda context, out: out.SetFromVector([float(self._cache.Eval(context)[1])]),
            {self._cache.ticket()})

    def get_color_image_input_port(self):
        return self._image_port

    def get_grasp_point_input_port(self):
        return self._grasp_port

    def get_contour_output_port(self):
        return self._contour_port

    def get_status_output_port(self):
        return self._status_port

    def _calc_extraction(self, context, value):
        image = self._image_port.Eval(context)
        rgb = np.asarray(image.data)
        if rgb.size == 0:
            value.set_value((np.full(2 * self._K, np.nan), ExtractionStatus.OBJECT_LOST))
            return
        value.set_value(extract_closed_contour(rgb, np.asarray(self._grasp_port.Eval(context)),
                                               self._K, self._low, self._high,
                                               self._min_area))

