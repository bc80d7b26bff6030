"""Which part of a cable's centre line an occluder hides (issue 27), from the depth image.

A thin object gives a depth test no outline to read across (``systems.occluded_outline``
does for plates): a bar in front of a cable cuts its blob in pieces and, dark as the cable
is, may itself be segmented as cable. What tells them apart is the cable's own depth: the
last frame's centre line knows it along its length (``CableMemory``: its samples, their
depths, the cable's width). Within a tube around that centre line, a pixel more than
``HIDE_MARGIN`` nearer than the cable's depth at the nearest point of it is an occluder's
(``occluder_pixels``): taken out of the cable's mask, and where the cable runs under it
the tube is laid in (the last frame's centre line, drawn at the cable's width: the
hidden stretch keeps the shape it had when last seen, its ends join the seen pieces).
The centre line is then extracted from that mask as always (``centre_line_of``, its
checks and Algorithm 2: arc length along the whole cable), and the samples that fall
on the occluder are hidden (NaN: ``systems.occlusion`` fills them from the servo's
window). With nothing nearer in the tube the frame is the unoccluded extraction, bit for
bit; with no memory yet (the first frame) nothing is hidden.
"""
from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.sensors import ImageDepth32F
from scipy.spatial import cKDTree

from systems.contour_depth import bilinear_depths
from systems.contour_extractor import (
    DARK,
    END_TOLERANCE,
    MAX_WIDTH,
    OpenContourExtractor,
    cable_mask,
    centre_line_of,
)
from systems.contour_sampling import resample_polyline
from systems.image_stage import ExtractionStatus
from systems.occluded_outline import camera_depth
from systems.segmentation import Segmentation, component_through

#: m nearer than the cable's depth there: an occluder's pixel.
HIDE_MARGIN = 0.05
#: Points of the remembered line (about a pixel apart) over which a seen piece's pixels
#: at its cut are averaged: the middle of the cut, where the laid-in stretch joins it.
ANCHOR_SPAN = 2
#: px around the last centre line searched for occluders (half the widest cable).
TUBE_PX = 0.5 * MAX_WIDTH
#: px an occluder's pixels grow by before they hide a sample (the blend of its edge).
HIDE_GROW = 2


class CableMemory(NamedTuple):
    """The last frame's centre line: its polyline (N x 2 px, before Algorithm 2's
    samples: ``centre_line_of``'s), the cable's depth along it (N, m; NaN: not known)
    and the cable's mean width (px)."""

    line: np.ndarray
    depths: np.ndarray
    width: float


def _known_depths(memory: CableMemory) -> np.ndarray:
    """The memory's depths, a point of unknown depth given its neighbours' (linear along
    the line; NaN when none is known)."""
    depths = np.asarray(memory.depths, dtype=float)
    known = np.isfinite(depths)
    if not known.any() or known.all():
        return depths
    index = np.arange(len(depths))
    return np.interp(index, index[known], depths[known])


def occluder_pixels(depth_image: np.ndarray, memory: CableMemory, near: float, far: float,
                    margin: float = HIDE_MARGIN, tube: float = TUBE_PX
                    ) -> tuple[np.ndarray, np.ndarray]:
    """A boolean image: the pixels within ``tube`` px of the memory's centre line whose
    depth is more than ``margin`` nearer than the cable's at the nearest point of it; and
    each pixel's distance from that centre line (px)."""
    height, width = depth_image.shape
    points, depths = memory.line, _known_depths(memory)
    line = np.full((height, width), 255, np.uint8)
    cv2.polylines(line, [np.round(points).astype(np.int32)], False, 0, 1)
    distance = cv2.distanceTransform(line, cv2.DIST_L2, 3)
    hidden = np.zeros((height, width), bool)
    if not np.any(np.isfinite(depths)):
        return hidden, distance
    v, u = np.nonzero(distance <= tube)
    values = depth_image[v, u]
    nearest = cKDTree(points).query(np.column_stack([u, v]))[1]
    with np.errstate(invalid="ignore"):
        nearer = np.isfinite(values) & (values >= near) & (values <= far) & \
            (values < depths[nearest] - margin)
    hidden[v[nearer], u[nearer]] = True
    return hidden, distance


def _near_ends(shape, ends: np.ndarray, clearances) -> np.ndarray:
    """The pixels within ``clearances[j]`` px of the known end j: what holds the cable
    there (the clamp, the gripper: the extraction's end tolerance) is no occluder."""
    v, u = np.indices(shape)
    near = np.zeros(shape, bool)
    for end, clearance in zip(np.asarray(ends, dtype=float).reshape(2, 2), clearances,
                              strict=True):
        near |= np.hypot(u - end[0], v - end[1]) <= clearance
    return near


def occluders(nearer: np.ndarray, touching: np.ndarray) -> np.ndarray | None:
    """The connected regions of ``nearer`` pixels that reach a ``touching`` one (over
    the cable, away from what holds its ends: a region wholly at an end, the gripper in
    front of the cable it holds, is none); None when there is none."""
    count, labels = cv2.connectedComponents(nearer.astype(np.uint8), connectivity=8)
    hit = np.unique(labels[nearer & touching])
    hit = hit[hit > 0]
    return np.isin(labels, hit) if hit.size else None


def bridged_mask(mask: np.ndarray, occluder: np.ndarray, distance: np.ndarray,
                 memory: CableMemory, ends: np.ndarray) -> np.ndarray:
    """The cable's mask (uint8 0 / 255) with the occluder's pixels taken out and its
    pieces joined where the occluder parts them: the pieces near the remembered centre
    line (``distance`` from it, px) in their order along it, the known ends first and
    last; between two that the occluder parts (the straight way from one to the next
    runs over it), the remembered line's stretch between them laid in at the cable's
    width, moved to leave the one and join the other."""
    cleaned = np.where(occluder, 0, mask).astype(np.uint8)
    grown = cv2.dilate(occluder.astype(np.uint8), np.ones((2 * HIDE_GROW + 1,) * 2, np.uint8))
    count, labels = cv2.connectedComponents(cleaned, connectivity=8)
    line = memory.line
    tree = cKDTree(line)
    ends = np.asarray(ends, dtype=float).reshape(2, 2)
    anchors = [(0, ends[0], 0, ends[0])]  # (first index, its pixel, last index, its pixel)
    for label in range(1, count):
        v, u = np.nonzero(labels == label)
        if np.min(distance[v, u]) > TUBE_PX:
            continue  # not the cable's: far from where it was
        pixels = np.column_stack([u, v]).astype(float)
        index = tree.query(pixels)[1]
        low, high = index.min(), index.max()  # where it starts and ends along the line:
        anchors.append((low, pixels[index <= low + ANCHOR_SPAN].mean(axis=0),  # the middle
                        high, pixels[index >= high - ANCHOR_SPAN].mean(axis=0)))  # of its cut
    anchors.append((len(line) - 1, ends[1], len(line) - 1, ends[1]))
    anchors.sort(key=lambda anchor: anchor[0])
    thickness = max(int(round(memory.width)), 1)
    for (_, _, leave, start), (enter, stop, _, _) in zip(anchors[:-1], anchors[1:],
                                                         strict=True):
        if enter <= leave or not _parted(grown, start, stop):
            continue
        stretch = _moved(line[leave:enter + 1], start - line[leave], stop - line[enter])
        cv2.polylines(cleaned, [np.round(np.vstack([start, stretch, stop])).astype(np.int32)],
                      False, 255, thickness)
    return cleaned


def _parted(occluder: np.ndarray, start: np.ndarray, stop: np.ndarray) -> bool:
    """Whether the straight way from ``start`` to ``stop`` (px) runs over the occluder
    for at least half of it (longer than a pixel: pieces that touch need no bridge)."""
    length = float(np.linalg.norm(stop - start))
    if length < 2.0:
        return False
    points = start + np.linspace(0.0, 1.0, int(np.ceil(length)) + 1)[:, None] * (stop - start)
    height, width = occluder.shape
    u = np.clip(np.round(points[:, 0]).astype(int), 0, width - 1)
    v = np.clip(np.round(points[:, 1]).astype(int), 0, height - 1)
    return bool(np.mean(occluder[v, u] > 0) >= 0.5)


def _moved(stretch: np.ndarray, lead: np.ndarray, trail: np.ndarray) -> np.ndarray:
    """``stretch`` (N x 2) moved by an offset blended along it from ``lead`` (before its
    first point) to ``trail`` (after its last)."""
    share = np.linspace(0.0, 1.0, len(stretch) + 2)[1:-1, None]
    return stretch + (1.0 - share) * lead + share * trail


def hidden_samples(samples: np.ndarray, occluder: np.ndarray,
                   grow: int = HIDE_GROW) -> np.ndarray:
    """Which samples (K x 2 px) fall on the occluder's pixels grown by ``grow`` px, or
    off the image."""
    height, width = occluder.shape
    grown = cv2.dilate(occluder.astype(np.uint8), np.ones((2 * grow + 1,) * 2, np.uint8))
    u, v = np.round(samples[:, 0]).astype(int), np.round(samples[:, 1]).astype(int)
    inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
    hidden = ~inside
    hidden[inside] = grown[v[inside], u[inside]] > 0
    return hidden


def cable_depths(depth_image: np.ndarray, mask: np.ndarray, points: np.ndarray,
                 near: float, far: float) -> np.ndarray:
    """The depths at ``points`` (N x 2 px) of the cable's own pixels (``mask``): NaN at a
    point whose pixel is not the cable's (an end in the gripper, a pixel of background)."""
    height, width = mask.shape
    u = np.clip(np.round(points[:, 0]).astype(int), 0, width - 1)
    v = np.clip(np.round(points[:, 1]).astype(int), 0, height - 1)
    return np.where(mask[v, u] > 0, bilinear_depths(depth_image, points, near, far), np.nan)


def mean_width(blob: np.ndarray) -> float:
    """A thin blob's mean width (px): twice its area per perimeter."""
    contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    area = sum(cv2.contourArea(c) for c in contours)
    perimeter = sum(cv2.arcLength(c, True) for c in contours)
    return 2.0 * area / max(perimeter, 1.0)


class OccludedCentreLine(NamedTuple):
    """One frame's extraction: the contour (2K px, hidden samples NaN), its status, the
    next region of interest, the whole centre line (2K, hidden samples where the memory
    puts them: the jump check's), the next memory (None: keep the last) and the share
    of samples hidden."""

    contour: np.ndarray
    status: ExtractionStatus
    roi: np.ndarray | None
    whole: np.ndarray | None
    memory: CableMemory | None
    hidden_fraction: float


def occluded_centre_line(mask: np.ndarray, depth_image: np.ndarray, ends: np.ndarray,
                         num_samples: int, memory: CableMemory | None, depth_range,
                         roi: np.ndarray | None = None, min_area: float = 100.0,
                         roi_dilation: int = 15,
                         end_tolerance=(END_TOLERANCE, END_TOLERANCE),
                         image: np.ndarray | None = None) -> OccludedCentreLine:
    """``centre_line_of`` on the cable's segmented ``mask`` with what an occluder hides
    told by ``depth_image`` (m, the same camera's) against ``memory`` (see the module);
    ``image``: sub-pixel edges where nothing is hidden (an occluded frame's sides are the
    mask's: the laid-in stretch has no edge in the image)."""
    near, far = (float(value) for value in depth_range)
    depth_image = np.asarray(depth_image, dtype=float)
    occluder = None
    if memory is not None:
        nearer, distance = occluder_pixels(depth_image, memory, near, far)
        occluder = occluders(nearer, (distance <= 0.5 * memory.width + HIDE_GROW) &
                             ~_near_ends(nearer.shape, ends, end_tolerance))
    if occluder is None:
        line, status, next_roi = centre_line_of(mask, ends, num_samples, roi, min_area,
                                                roi_dilation, end_tolerance, image, True)
        if status != ExtractionStatus.OK:
            return OccludedCentreLine(line, status, next_roi, None, None, 0.0)
        centre = resample_polyline(line, num_samples, closed=False).ravel()
        blob = component_through(mask, np.asarray(ends, dtype=float).reshape(2, 2),
                                 end_tolerance)[0]
        return OccludedCentreLine(centre, status, next_roi, centre, CableMemory(
            line, cable_depths(depth_image, mask, line, near, far), mean_width(blob)), 0.0)
    bridged = bridged_mask(mask, occluder, distance, memory, ends)
    line, status, next_roi = centre_line_of(bridged, ends, num_samples, roi, min_area,
                                            roi_dilation, end_tolerance, polyline=True)
    if status != ExtractionStatus.OK:
        return OccludedCentreLine(line, status, next_roi, None, None, 0.0)
    points, flags = spliced(line, hidden_samples(line, occluder), memory.line,
                            _known_depths(memory), ends)
    samples = resample_polyline(points[:, :2], num_samples, closed=False)
    hidden = flags[cKDTree(points[:, :2]).query(samples)[1]]
    depths = np.where(flags, points[:, 2], cable_depths(
        depth_image, np.where(occluder, 0, mask), points[:, :2], near, far))
    centre = samples.ravel()
    return OccludedCentreLine(np.where(np.repeat(hidden, 2), np.nan, centre), status,
                              next_roi, centre, CableMemory(points[:, :2], depths,
                                                            memory.width),
                              float(np.mean(hidden)))


def spliced(dense: np.ndarray, hidden: np.ndarray, line: np.ndarray, depths: np.ndarray,
            ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The centre line ``dense`` (N x 2) with each ``hidden`` run of it replaced by the
    remembered ``line``'s stretch (M x 2, its ``depths``) between the feet of the run's
    seen neighbours on it, moved so as to leave one and join the other (an offset blended
    along it; at an end of the cable, from the known end in ``ends``, 2 x 2): a hidden
    stretch is as long as it was when last seen, so the seen samples keep their places
    along the cable. Returns the points (P x 3: u, v and the remembered depth, NaN on
    the seen ones) and which are hidden."""
    tree = cKDTree(line)
    ends = np.asarray(ends, dtype=float).reshape(2, 2)
    pieces, flags = [], []
    for seen, run in _runs(hidden):
        if seen:
            pieces.append(np.column_stack([dense[run], np.full(len(run), np.nan)]))
            flags.append(np.zeros(len(run), bool))
            continue
        before = dense[run[0] - 1] if run[0] > 0 else None
        after = dense[run[-1] + 1] if run[-1] + 1 < len(dense) else None
        first = 0 if before is None else int(tree.query(before)[1]) + 1
        last = len(line) - 1 if after is None else int(tree.query(after)[1]) - 1
        if last < first:
            continue  # the hidden run is shorter than the line's spacing
        lead = ends[0] - line[0] if before is None else before - line[first - 1]
        trail = ends[1] - line[-1] if after is None else after - line[last + 1]
        pieces.append(np.column_stack([_moved(line[first:last + 1], lead, trail),
                                       depths[first:last + 1]]))
        flags.append(np.ones(last + 1 - first, bool))
    return np.vstack(pieces), np.concatenate(flags)


def _runs(flags: np.ndarray):
    """(flag is False, the indices of the run) for each run of equal ``flags``."""
    edges = np.flatnonzero(np.diff(flags.astype(int))) + 1
    for run in np.split(np.arange(len(flags)), edges):
        yield not flags[run[0]], run


class OccludedOpenContourExtractor(OpenContourExtractor):
    """Open-contour (cable) extraction that tells the samples an occluder hides from the
    same camera's depth image (see the module).

    .. pydrake_system::

        name: OccludedOpenContourExtractor
        input_ports:
        - color_image
        - end_points
        - depth_image
        output_ports:
        - contour
        - status
        - hidden_fraction

    As ``OpenContourExtractor`` (the mask method), with each hidden sample NaN;
    ``depth_image`` an ``ImageDepth32F`` (m), the colour image's camera's;
    ``hidden_fraction`` the share of the K samples hidden. The cable's memory (the last
    centre line, its depths and width: ``CableMemory``) is abstract state beside the ROI,
    updated at the same instants.
    """

    def __init__(self, num_samples: int, depth_range, period: float | None = 1.0 / 30.0,
                 segmentation: Segmentation = DARK, end_tolerance=(END_TOLERANCE,
                                                                   END_TOLERANCE),
                 edges: str = "pixel"):
        self._range = tuple(float(value) for value in depth_range)
        self._depth_port = None
        super().__init__(num_samples, period, segmentation, end_tolerance=end_tolerance,
                         edges=edges)

    def _declare_contour_outputs(self, prerequisites: set) -> None:
        # The base declares its state, then its outputs: the depth port and the memory
        # join its prerequisites here, before the outputs exist.
        self._depth_port = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F()))
        self._memory_state = self.DeclareAbstractState(AbstractValue.Make(_NoMemory()))
        super()._declare_contour_outputs(prerequisites | {
            self._depth_port.ticket(), self.abstract_state_ticket(self._memory_state)})
        self._fraction_port = self.DeclareVectorOutputPort(
            "hidden_fraction", 1, lambda context, output: output.SetFromVector(
                [self._cache.Eval(context)[5]]), {self._cache.ticket()})

    def get_depth_image_input_port(self):
        return self._depth_port

    def get_hidden_fraction_output_port(self):
        return self._fraction_port

    def memory(self, context) -> CableMemory | None:
        """The cable's memory in ``context`` (None: none yet)."""
        memory = context.get_abstract_state(self._memory_state).get_value()
        return None if isinstance(memory, _NoMemory) else memory

    def _calc_extraction(self, context, value):
        self._tracked_extraction(context, value, (
            np.full(2 * self._K, np.nan), ExtractionStatus.OBJECT_LOST, None, None, None,
            0.0), self._extract)

    def _extract(self, context, rgb: np.ndarray) -> tuple:
        depth = camera_depth(self._depth_port.Eval(context), rgb)
        ends, roi = np.asarray(self._ends_port.Eval(context)), self.region_of_interest(context)
        if not np.all(np.isfinite(ends)):
            return (np.full(2 * self._K, np.nan), ExtractionStatus.OBJECT_LOST, roi, None,
                    None, 0.0)
        ends = ends.reshape(2, 2)
        result = occluded_centre_line(
            cable_mask(rgb, ends, roi, self._segmentation, self._min_area), depth, ends,
            self._K, self.memory(context), self._range, roi, self._min_area, self._dilation,
            self._end_tolerance, rgb if self._edges == "subpixel" else None)
        checked = self._jump_checked(context, result.contour, result.status, result.roi,
                                     result.whole)
        seen = checked[1] == ExtractionStatus.OK
        return (*checked, result.memory if seen else None,
                result.hidden_fraction if seen else 0.0)

    def _track_roi(self, context, state):
        super()._track_roi(context, state)
        memory = self._cache.Eval(context)[4]
        if memory is not None:
            state.get_mutable_abstract_state(int(self._memory_state)).set_value(memory)


class _NoMemory:
    """Marker value: no centre line remembered yet."""
