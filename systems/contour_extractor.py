"""Contour extractor: image -> ordered contour (paper Sect. 6.1).

Closed contours (rigid objects, sponges): HSV segmentation of the uniformly
coloured object, Gaussian blur of size 3, ``cv2.findContours``, then the shared
image-space sampling (``systems.contour_sampling``): Algorithm 2 to exactly K
points, clockwise from the ray grasp point -> centroid. The grasp point pixel is
an input (the paper tracks the end-effector with a marker).

Open contours (cables): inside a region of interest, thresholding (a dark cable
on a light table), morphological opening; the mask, dilated, becomes the next
frame's region of interest (kept in the Context); ``cv2.findContours`` gives the
boundary around the cable, which is split at the two known ends (clamp and
gripper pixels, an input) into its two sides; each side is resampled to K points
(Algorithm 2) and the two are merged point-wise into the centre line.

Beside the contour it reports a status: OK, OBJECT_LOST (no blob of the object's
colour, or too small), or CONTOUR_REJECTED (the blob touches the image border,
i.e. the object is leaving the field of view, so its outline is not its contour).
When the status is not OK the contour output is NaN: the servo must not use it.
"""

import cv2
import numpy as np
from pydrake.common.value import AbstractValue

from systems.appearance import BLUE_HSV, DARK_MAX_VALUE
from systems.contour_sampling import closed_contour_samples, resample_polyline, signed_area
from systems.image_stage import ExtractionStatus, ImageStage, segment_hsv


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


def segment_dark(rgb: np.ndarray, max_value: int, roi: np.ndarray | None,
                 max_saturation: int = 80) -> np.ndarray:
    """Binary mask of the dark, colourless pixels (HSV value <= max_value, saturation
    <= max_saturation: shaded coloured parts such as the arm's are excluded) inside
    the ROI mask, after a 3x3 morphological opening (removes speckle)."""
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb[:, :, :3]), cv2.COLOR_RGB2HSV)
    dark = (hsv[:, :, 2] <= max_value) & (hsv[:, :, 1] <= max_saturation)
    mask = np.where(dark, 255, 0).astype(np.uint8)
    if roi is not None:
        mask &= roi
    return cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))


def split_at_ends(boundary: np.ndarray, first_end: np.ndarray,
                  last_end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two sides of a closed boundary around a thin object, each from the boundary
    point nearest ``first_end`` to the one nearest ``last_end``."""
    i = int(np.argmin(np.linalg.norm(boundary - first_end, axis=1)))
    j = int(np.argmin(np.linalg.norm(boundary - last_end, axis=1)))
    if i == j:
        raise ValueError("the two ends of the open contour meet")
    rolled = np.roll(boundary, -i, axis=0)
    k = (j - i) % len(boundary)
    side_a = rolled[:k + 1]
    side_b = np.vstack([rolled[k:], rolled[:1]])[::-1]
    return side_a, side_b


def trim_to_ends(centre_line: np.ndarray, first_end: np.ndarray,
                 last_end: np.ndarray) -> np.ndarray:
    """The centre line cut where it passes the known ends, which become its end points.

    The boundary of a thick object extends past its ends (a cable's caps): without
    this, the samples spread over a longer curve than the object's centre line.
    """
    i = int(np.argmin(np.linalg.norm(centre_line - first_end, axis=1)))
    j = int(np.argmin(np.linalg.norm(centre_line - last_end, axis=1)))
    if j - i < 1:
        raise ValueError("the known ends are not in order along the centre line")
    return np.vstack([first_end, centre_line[i + 1:j], last_end])


def extract_open_contour(rgb: np.ndarray, ends: np.ndarray, num_samples: int,
                         roi: np.ndarray | None = None, max_value: int = DARK_MAX_VALUE,
                         min_area: float = 100.0, roi_dilation: int = 15
                         ) -> tuple[np.ndarray, ExtractionStatus, np.ndarray | None]:
    """The centre line c (2K,) of a thin dark object from ``ends`` = [u0, v0, u1, v1]
    (first sample first), a status, and the region of interest for the next frame."""
    mask = segment_dark(rgb, max_value, roi)
    if roi is not None and (np.count_nonzero(mask) < min_area or np.any(
            mask & (roi - cv2.erode(roi, np.ones((3, 3), np.uint8))))):
        # Nothing in the ROI, or the object reaches its border: it moved further than
        # the ROI margin since the last frame. Search the whole image, do not cut it.
        mask = segment_dark(rgb, max_value, None)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    lost = (np.full(2 * num_samples, np.nan), ExtractionStatus.OBJECT_LOST, roi)
    if not contours or not np.all(np.isfinite(ends)):
        return lost
    largest = max(contours, key=cv2.contourArea)
    if cv2.contourArea(largest) < min_area:
        return lost
    boundary = largest[:, 0, :].astype(float)
    h, w = mask.shape
    if (boundary[:, 0].min() <= 0 or boundary[:, 1].min() <= 0
            or boundary[:, 0].max() >= w - 1 or boundary[:, 1].max() >= h - 1):
        return np.full(2 * num_samples, np.nan), ExtractionStatus.CONTOUR_REJECTED, roi
    ends = np.asarray(ends, dtype=float).reshape(2, 2)
    try:
        side_a, side_b = split_at_ends(boundary, ends[0], ends[1])
        dense = 4 * num_samples
        centre = 0.5 * (resample_polyline(side_a, dense, closed=False)
                        + resample_polyline(side_b, dense, closed=False))
        centre = resample_polyline(trim_to_ends(centre, ends[0], ends[1]), num_samples,
                                   closed=False)
    except ValueError:
        return np.full(2 * num_samples, np.nan), ExtractionStatus.CONTOUR_REJECTED, roi
    blob = np.zeros_like(mask)
    cv2.drawContours(blob, [largest], -1, 255, thickness=-1)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * roi_dilation + 1,) * 2)
    return centre.ravel(), ExtractionStatus.OK, cv2.dilate(blob, kernel)


def extract_closed_contour(rgb: np.ndarray, grasp_point: np.ndarray, num_samples: int,
                           hsv_low=BLUE_HSV[0], hsv_high=BLUE_HSV[1],
                           min_area: float = 200.0) -> tuple[np.ndarray, ExtractionStatus]:
    """The contour vector c (2K,) of the object in an RGB(A) image, and a status."""
    outline, status = largest_outline(segment_hsv(rgb, hsv_low, hsv_high), min_area)
    if status != ExtractionStatus.OK or not np.all(np.isfinite(grasp_point)):
        lost = ExtractionStatus.OBJECT_LOST if status == ExtractionStatus.OK else status
        return np.full(2 * num_samples, np.nan), lost
    return closed_contour_samples(outline, grasp_point, num_samples), status


class _Extractor(ImageStage):
    """What both extractors share: a ``contour`` (2K) output beside the status."""

    def __init__(self, num_samples: int):
        super().__init__()
        self._K = num_samples

    def _declare_contour_outputs(self, prerequisites: set) -> None:
        self._declare_outputs("contour", 2 * self._K, prerequisites)

    def get_contour_output_port(self):
        return self._value_port


class ContourExtractor(_Extractor):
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
        super().__init__(num_samples)
        self._low, self._high, self._min_area = hsv_low, hsv_high, min_area
        self._grasp_port = self.DeclareVectorInputPort("grasp_point", 2)
        self._declare_contour_outputs({self._grasp_port.ticket()})

    def get_grasp_point_input_port(self):
        return self._grasp_port

    def _calc_extraction(self, context, value):
        rgb = self._rgb(context)
        if rgb.size == 0:
            value.set_value((np.full(2 * self._K, np.nan), ExtractionStatus.OBJECT_LOST))
            return
        value.set_value(extract_closed_contour(rgb, np.asarray(self._grasp_port.Eval(context)),
                                               self._K, self._low, self._high,
                                               self._min_area))


class OpenContourExtractor(_Extractor):
    """Open-contour (cable) extraction from a colour image, with a tracked ROI.

    .. pydrake_system::

        name: OpenContourExtractor
        input_ports:
        - color_image
        - end_points
        output_ports:
        - contour
        - status

    ``end_points`` = [u0, v0, u1, v1]: the two known ends (the clamped tip, first
    sample, and the gripper). The region of interest (the previous frame's dilated
    cable mask; the whole image at first) is abstract state, updated every
    ``period`` at the instants the servo samples, so contexts stay independent.
    """

    def __init__(self, num_samples: int = 50, period: float = 1.0 / 30.0,
                 max_value: int = DARK_MAX_VALUE, min_area: float = 100.0, roi_dilation: int = 15):
        super().__init__(num_samples)
        self._max_value, self._min_area, self._dilation = max_value, min_area, roi_dilation
        self._ends_port = self.DeclareVectorInputPort("end_points", 4)
        self._roi_state = self.DeclareAbstractState(AbstractValue.Make(_NoRoi()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._track_roi)
        self._declare_contour_outputs({self._ends_port.ticket(),
                               self.abstract_state_ticket(self._roi_state)})

    def get_end_points_input_port(self):
        return self._ends_port

    def region_of_interest(self, context) -> np.ndarray | None:
        roi = context.get_abstract_state(self._roi_state).get_value()
        return None if isinstance(roi, _NoRoi) else roi

    def _calc_extraction(self, context, value):
        rgb = self._rgb(context)
        if rgb.size == 0:
            value.set_value((np.full(2 * self._K, np.nan), ExtractionStatus.OBJECT_LOST, None))
            return
        value.set_value(extract_open_contour(
            rgb, np.asarray(self._ends_port.Eval(context)), self._K,
            self.region_of_interest(context), self._max_value, self._min_area,
            self._dilation))

    def _track_roi(self, context, state):
        _, status, roi = self._cache.Eval(context)
        if status == ExtractionStatus.OK:
            state.get_mutable_abstract_state(int(self._roi_state)).set_value(roi)


class _NoRoi:
    """Marker value: no region of interest yet (search the whole image)."""
