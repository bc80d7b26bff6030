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

from systems.appearance import BLUE_HSV
from systems.contour_sampling import closed_contour_samples, resample_polyline
from systems.geodesic import geodesic_centre_line
from systems.image_stage import ExtractionStatus, ImageStage, segment_hsv
from systems.segmentation import Segmentation, component_through, segment
from systems.subpixel import EDGE_REACH, outward_normals, refine_boundary

DARK = Segmentation("dark")
EXTRACTION_METHODS = ("mask", "geodesic")
#: Where the outline's points are: on the segmented pixels' boundary (``pixel``), or moved
#: onto the image's edge along their normals (``subpixel``: ``systems.subpixel``).
EDGES = ("pixel", "subpixel")


def checked_edges(edges: str) -> str:
    """``edges`` if it is one of ``EDGES``; a ValueError naming them otherwise."""
    if edges not in EDGES:
        raise ValueError(f"edges must be one of {EDGES}, got {edges!r}")
    return edges


def blob_contours(mask: np.ndarray, min_area: float, min_piece: float | None = None
                  ) -> list[np.ndarray]:
    """The outer boundaries (each N x 2, through the centres of the blob's border pixels)
    of the mask's blobs, the largest first (the first found on a tie), those of at least
    ``min_piece`` px (None: the largest alone); none unless the largest has ``min_area``."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    areas = [cv2.contourArea(contour) for contour in contours]
    if not contours or max(areas) < min_area:
        return []
    order = sorted(range(len(contours)), key=lambda j: -areas[j])
    kept = order[:1] if min_piece is None else [
        j for j in order if areas[j] >= min(min_piece, min_area) and len(contours[j]) >= 3]
    return [contours[j][:, 0, :].astype(float) for j in kept]


def largest_outline(mask: np.ndarray, min_area: float) -> tuple[np.ndarray | None,
                                                                ExtractionStatus]:
    """The outer boundary (N, 2) of the largest blob, in pixel coordinates, and a status.

    The boundary runs through the centres of the blob's border pixels; it is moved
    half a pixel outwards (along the polygon's normals) so that it lies on the
    object's edge, where the projected (exact) outline is.
    """
    blobs = blob_contours(mask, min_area)
    if not blobs:
        return None, ExtractionStatus.OBJECT_LOST
    points = blobs[0]
    h, w = mask.shape
    if (points[:, 0].min() <= 0 or points[:, 1].min() <= 0 or points[:, 0].max() >= w - 1
            or points[:, 1].max() >= h - 1):
        return None, ExtractionStatus.CONTOUR_REJECTED
    return offset_outline(points, 0.5), ExtractionStatus.OK


def offset_outline(points: np.ndarray, distance: float) -> np.ndarray:
    """Move each vertex of a closed polygon ``distance`` along its outward normal (from
    its two neighbours: ``outward_normals`` over one vertex either side)."""
    return points + distance * outward_normals(points, closed=True, half_window=1)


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


#: The widest (px) a thin object may be: a blob wider than this (median of its sides'
#: distance) has merged with something else, e.g. a textured background.
MAX_WIDTH = 30.0
#: How far (px) a known end may lie from the segmented object, by default (the
#: gantry's marker disc covers the cable's tip: ~7 px from 1 m). An arm's wrist hides
#: more of the held end: the sensor passes a tolerance per end.
END_TOLERANCE = 10.0


def _rejected(num_samples: int, roi):
    return np.full(2 * num_samples, np.nan), ExtractionStatus.CONTOUR_REJECTED, roi


def extract_open_contour(rgb: np.ndarray, ends: np.ndarray, num_samples: int,
                         roi: np.ndarray | None = None,
                         segmentation: Segmentation = DARK, min_area: float = 100.0,
                         roi_dilation: int = 15, end_tolerance=(END_TOLERANCE, END_TOLERANCE),
                         edges: str = "pixel"
                         ) -> tuple[np.ndarray, ExtractionStatus, np.ndarray | None]:
    """The centre line c (2K,) of a thin object from ``ends`` = [u0, v0, u1, v1] (first
    sample first), a status, and the region of interest for the next frame; ``edges``:
    of ``EDGES`` (the blob's sides on the image's edges before they are averaged).

    Honest status: OBJECT_LOST when nothing of the object is segmented near the ends;
    CONTOUR_REJECTED when no one segmented part reaches both known ends (a crossing
    cable cut it, or the ends are elsewhere), when the part touches the image border,
    when it is wider than ``MAX_WIDTH`` or its two sides part far more than it is wide
    (something else joined it), or when the centre line leaves a gap (to an end: beyond
    ``end_tolerance`` px, one per end). (``OpenContourExtractor`` also rejects a frame
    whose contour jumped implausibly from the previous frame's.)"""
    if not np.all(np.isfinite(ends)):
        return np.full(2 * num_samples, np.nan), ExtractionStatus.OBJECT_LOST, roi
    ends = np.asarray(ends, dtype=float).reshape(2, 2)
    return centre_line_of(cable_mask(rgb, ends, roi, segmentation, min_area), ends,
                          num_samples, roi, min_area, roi_dilation, end_tolerance,
                          rgb if edges == "subpixel" else None)


def cable_mask(rgb: np.ndarray, ends: np.ndarray, roi: np.ndarray | None,
               segmentation: Segmentation = DARK, min_area: float = 100.0) -> np.ndarray:
    """The thin object's segmented mask (uint8 0 / 255) within ``roi``; the whole
    image's when the ROI holds too little of it or it reaches the ROI's border (it moved
    further than the ROI's margin since the last frame: search everywhere, do not cut)."""
    mask = segment(rgb, segmentation, ends, roi)
    if roi is not None and (np.count_nonzero(mask) < min_area or np.any(
            mask & (roi - cv2.erode(roi, np.ones((3, 3), np.uint8))))):
        mask = segment(rgb, segmentation, ends, None)
    return mask


def centre_line_of(mask: np.ndarray, ends: np.ndarray, num_samples: int,
                   roi: np.ndarray | None = None, min_area: float = 100.0,
                   roi_dilation: int = 15, end_tolerance=(END_TOLERANCE, END_TOLERANCE),
                   image: np.ndarray | None = None, polyline: bool = False
                   ) -> tuple[np.ndarray, ExtractionStatus, np.ndarray | None]:
    """The shape stages of ``extract_open_contour`` on a segmented ``mask``: the blob
    through both ends, its sides (moved onto ``image``'s edges when given: the profile's
    inner end within 0.4 of the blob's mean width, so that it stays in the object), their
    mean, the checks, Algorithm 2 (``polyline``: the centre line before it, N x 2, whose
    arc-length samples are the contour)."""
    lost = (np.full(2 * num_samples, np.nan), ExtractionStatus.OBJECT_LOST, roi)
    ends = np.asarray(ends, dtype=float).reshape(2, 2)
    blob, reached = component_through(mask, ends, end_tolerance)
    if blob is None:
        return lost if not any(reached) else _rejected(num_samples, roi)
    contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    outline = max(contours, key=cv2.contourArea)
    if cv2.contourArea(outline) < min_area:
        return lost
    boundary = outline[:, 0, :].astype(float)
    h, w = mask.shape
    if (boundary[:, 0].min() <= 0 or boundary[:, 1].min() <= 0
            or boundary[:, 0].max() >= w - 1 or boundary[:, 1].max() >= h - 1):
        return _rejected(num_samples, roi)
    centre = _centre_between_sides(boundary, ends, num_samples, end_tolerance)
    if centre is None:
        return _rejected(num_samples, roi)
    if image is not None:  # the mean width of a thin blob: twice its area per perimeter
        # The checks decide on the segmented pixels alone; the edges only place the
        # sides (a refinement that breaks a check keeps the pixels' centre line).
        width = 2.0 * cv2.contourArea(outline) / max(cv2.arcLength(outline, True), 1.0)
        refined = _centre_between_sides(
            refine_boundary(image, offset_outline(boundary, 0.5),
                            reach=min(EDGE_REACH, 0.4 * width)),
            ends, num_samples, end_tolerance)
        centre = centre if refined is None else refined
    # A square (separable: ~10x faster than a disc of the same reach) is as good a
    # search region for the next frame.
    kernel = np.ones((2 * roi_dilation + 1,) * 2, np.uint8)
    centre = centre if polyline else resample_polyline(centre, num_samples,
                                                       closed=False).ravel()
    return centre, ExtractionStatus.OK, cv2.dilate(blob, kernel)


def _centre_between_sides(boundary: np.ndarray, ends: np.ndarray, num_samples: int,
                          end_tolerance) -> np.ndarray | None:
    """The mean of a thin blob's two sides (``boundary`` split at ``ends``), trimmed to
    the ends (N x 2); None when the sides part far more than the blob is wide (something
    else joined it) or the centre line leaves a gap."""
    try:
        side_a, side_b = split_at_ends(boundary, ends[0], ends[1])
        dense = 4 * num_samples
        side_a = resample_polyline(side_a, dense, closed=False)
        side_b = resample_polyline(side_b, dense, closed=False)
        width = np.linalg.norm(side_a - side_b, axis=1)[dense // 10:-(dense // 10)]
        if width.size and (np.median(width) > MAX_WIDTH or width.max() > max(
                2.5 * np.median(width), np.median(width) + 8.0)):
            return None
        trimmed = trim_to_ends(0.5 * (side_a + side_b), ends[0], ends[1])
        steps = np.linalg.norm(np.diff(trimmed, axis=0), axis=1)
        gap = max(4.0 * np.median(steps), 2.0 * END_TOLERANCE)
        if steps[1:-1].max(initial=0.0) > gap or steps[0] > gap + end_tolerance[0] or \
                steps[-1] > gap + end_tolerance[1]:
            return None
        return trimmed
    except ValueError:
        return None



def extract_closed_contour(rgb: np.ndarray, grasp_point: np.ndarray, num_samples: int,
                           hsv_low=BLUE_HSV[0], hsv_high=BLUE_HSV[1],
                           min_area: float = 200.0, start_rule: str = "ray",
                           edges: str = "pixel") -> tuple[np.ndarray, ExtractionStatus]:
    """The contour vector c (2K,) of the object in an RGB(A) image, and a status;
    ``edges``: of ``EDGES``."""
    outline, status = largest_outline(segment_hsv(rgb, hsv_low, hsv_high), min_area)
    if status != ExtractionStatus.OK or not np.all(np.isfinite(grasp_point)):
        lost = ExtractionStatus.OBJECT_LOST if status == ExtractionStatus.OK else status
        return np.full(2 * num_samples, np.nan), lost
    if edges == "subpixel":
        outline = refine_boundary(rgb, outline)
    return closed_contour_samples(outline, grasp_point, num_samples, start_rule), status


class _Extractor(ImageStage):
    """What both extractors share: a ``contour`` (2K) output beside the status."""

    def __init__(self, num_samples: int):
        super().__init__()
        self._K = num_samples

    def _declare_contour_outputs(self, prerequisites: set) -> None:
        self._declare_outputs("contour", 2 * self._K, prerequisites)

    def _declare_frame_state(self):
        """This frame's result, stamped with its time, for an extractor that tracks state
        from frame to frame: Drake applies its unrestricted update before the servo's
        discrete ones at the same instant, and the new state would make them extract the
        same image again. Returns the state's ticket."""
        self._frame_state = self.DeclareAbstractState(AbstractValue.Make((np.nan, None)))
        return self.abstract_state_ticket(self._frame_state)

    def _tracked_extraction(self, context, value, lost: tuple, extract) -> None:
        """``value``: the result the update stored for this instant's frame, else
        ``lost`` for an empty image, else ``extract(context, rgb)``."""
        stamp, extracted = context.get_abstract_state(self._frame_state).get_value()
        if stamp != context.get_time():  # not extracted by the update yet
            rgb = self._rgb(context)
            extracted = lost if rgb.size == 0 else extract(context, rgb)
        value.set_value(extracted)

    def _stamp(self, context, state, extracted) -> None:
        state.get_mutable_abstract_state(int(self._frame_state)).set_value(
            (context.get_time(), extracted))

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
    ``ExtractionStatus`` code. ``edges``: of ``EDGES``.
    """

    def __init__(self, num_samples: int = 50, hsv_low=BLUE_HSV[0], hsv_high=BLUE_HSV[1],
                 min_area: float = 200.0, start_rule: str = "ray", edges: str = "pixel"):
        super().__init__(num_samples)
        self._low, self._high, self._min_area = hsv_low, hsv_high, min_area
        self._start_rule, self._edges = start_rule, checked_edges(edges)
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
                                               self._min_area, self._start_rule, self._edges))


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
    cable mask; the whole image at first) and the previous frame's contour (for the
    jump check: a contour more than ``max_jump`` px (mean) from the previous frame's is
    rejected once; the next frame compares with it) are abstract state, updated every
    ``period`` at the instants the servo samples, so contexts stay independent; so is
    the frame's result, so that each frame is extracted once. ``period`` None: no
    tracking (a station that only settles and looks once, e.g. to record a target).
    ``segmentation``: see ``systems.segmentation`` (``dark`` for our renders, ``auto``
    for real light). ``method``: ``mask`` (segmentation, the blob, its sides) or
    ``geodesic`` (the cheapest path between the ends, ``systems.geodesic``); ``edges``
    (``mask``): of ``EDGES``.
    """

    def __init__(self, num_samples: int = 50, period: float | None = 1.0 / 30.0,
                 segmentation: Segmentation = DARK, min_area: float = 100.0,
                 roi_dilation: int = 15, end_tolerance=(END_TOLERANCE, END_TOLERANCE),
                 max_jump: float = 30.0, method: str = "mask", edges: str = "pixel"):
        super().__init__(num_samples)
        if method not in EXTRACTION_METHODS:
            raise ValueError(f"extraction must be one of {EXTRACTION_METHODS}, got {method!r}")
        self._max_jump, self._method = float(max_jump), method
        self._edges = checked_edges(edges)
        self._segmentation, self._min_area, self._dilation = segmentation, min_area, roi_dilation
        self._end_tolerance = tuple(float(t) for t in end_tolerance)
        self._ends_port = self.DeclareVectorInputPort("end_points", 4)
        self._roi_state = self.DeclareAbstractState(AbstractValue.Make(_NoRoi()))
        self._previous_state = self.DeclareAbstractState(AbstractValue.Make(
            np.full(2 * num_samples, np.nan)))
        frame_ticket = self._declare_frame_state()
        if period is not None:  # None: no tracking (each evaluation searches afresh)
            self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._track_roi)
        self._declare_contour_outputs({self._ends_port.ticket(),
                                       self.abstract_state_ticket(self._roi_state),
                                       self.abstract_state_ticket(self._previous_state),
                                       frame_ticket})

    def get_end_points_input_port(self):
        return self._ends_port

    def region_of_interest(self, context) -> np.ndarray | None:
        roi = context.get_abstract_state(self._roi_state).get_value()
        return None if isinstance(roi, _NoRoi) else roi

    def _calc_extraction(self, context, value):
        self._tracked_extraction(context, value, (
            np.full(2 * self._K, np.nan), ExtractionStatus.OBJECT_LOST, None, None),
            self._extract)

    def _extract(self, context, rgb: np.ndarray) -> tuple:
        ends, roi = np.asarray(self._ends_port.Eval(context)), self.region_of_interest(context)
        if self._method == "geodesic":
            contour, status, roi = geodesic_centre_line(rgb, ends, self._K, roi,
                                                        roi_dilation=self._dilation)
        else:
            contour, status, roi = extract_open_contour(
                rgb, ends, self._K, roi, self._segmentation, self._min_area, self._dilation,
                end_tolerance=self._end_tolerance, edges=self._edges)
        return self._jump_checked(context, contour, status, roi)

    def _jump_checked(self, context, contour: np.ndarray, status: ExtractionStatus, roi,
                      whole: np.ndarray | None = None) -> tuple:
        """(contour, status, roi, the candidate the next frame compares with): a contour
        ``whole`` (``contour`` itself unless given: one with hidden samples) too far from
        the previous frame's is rejected."""
        if status != ExtractionStatus.OK:
            return contour, status, roi, None
        whole = contour if whole is None else whole
        previous = context.get_abstract_state(self._previous_state).get_value()
        jump = np.mean(np.linalg.norm((whole - previous).reshape(-1, 2), axis=1))
        if np.all(np.isfinite(previous)) and jump > self._max_jump:
            return np.full(2 * self._K, np.nan), ExtractionStatus.CONTOUR_REJECTED, roi, whole
        return contour, status, roi, whole

    def _track_roi(self, context, state):
        extracted = self._cache.Eval(context)
        roi, candidate = extracted[2:4]
        self._stamp(context, state, extracted)
        if candidate is not None:  # extracted (even if rejected as a jump)
            state.get_mutable_abstract_state(int(self._roi_state)).set_value(roi)
            state.get_mutable_abstract_state(int(self._previous_state)).set_value(
                np.array(candidate, copy=True))


class _NoRoi:
    """Marker value: no region of interest yet (search the whole image)."""
