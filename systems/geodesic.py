"""A cable's centre line as the cheapest path between its two known ends.

The cost of a pixel is how unlike the cable it is (the colour model of
``systems.segmentation``: Lab distance to the cable's colour against the local
background's, p = d_obj / (d_obj + d_bg) in [0, 1]); the path that minimises the summed
cost from one end to the other (Dijkstra on the 8-connected pixel grid, within a window
around the ends) follows the cable through breaks in its colour (highlights, shading)
and across other cables, where a mask would be cut. It is the centre line: resampled by
Algorithm 2 to K points. Honest status: ``contour_rejected`` when more than
``background_limit`` of the path runs through background-like pixels (p > 0.5): the
path had to leave the cable (it is hidden, or the ends are not its ends); or when the
cable's sides are hardly more background-like than its centre line (``side_contrast``
below ``MIN_SIDE_CONTRAST``): the colour model cannot tell it from its surroundings.

The cheapest path hugs the inside of bends (a shortcut within the cable's width); each
sample is then moved, along the path's normal, to the middle of the cable's cross-section
there (the run of cable-like pixels through it), where that cross-section is no wider than
``CROSS_SECTION_SPREAD`` times the median one (a crossing or a cable-coloured background
widens it: those samples stay), and the result is resampled (Algorithm 2) again. On the
Ariadne photographs this halves the median error (1.77 -> 0.95 px, ``benchmarks.real_images``).
"""

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from systems.contour_sampling import resample_polyline
from systems.image_stage import ExtractionStatus
from systems.segmentation import colour_distances

FLOOR = 0.02  # cost of a perfect cable pixel: keeps the path short
STEPS = ((0, 1), (1, 0), (1, 1), (1, -1))
REACH = 20.0  # px either side of a sample searched for the cable's cross-section
CROSS_SECTION_SPREAD = 1.5
#: How much more background-like than the centre line the cable's two sides must be (the
#: median over the samples of the larger side's p minus the centre's, 4 px beyond half the
#: cable's width): below it the colour model cannot tell this cable from what lies around
#: it, and the path may cut through that (measured on the Ariadne photographs: every path
#: ok but more than 10 px off had a contrast below 0.37, pale cables on the pale cloth and
#: a blue cable on a blue-and-green print; 7 of 111 right ones were below 0.4).
MIN_SIDE_CONTRAST = 0.4


def unlikeness(rgb: np.ndarray, ends: np.ndarray) -> np.ndarray | None:
    """p in [0, 1] per pixel: 0 the cable's colour, 1 the background's."""
    distances = colour_distances(rgb, ends)
    if distances is None:
        return None
    to_object, to_backdrop = distances
    return to_object / (to_object + to_backdrop + 1e-9)


def cheapest_path(cost: np.ndarray, start, goal) -> np.ndarray:
    """Pixel path (N, 2) (u, v) from ``start`` to ``goal`` minimising the summed cost
    (the mean of the two pixels' costs times the step length)."""
    h, w = cost.shape
    index = np.arange(h * w).reshape(h, w)
    flat = cost.ravel()
    rows, cols, weights = [], [], []
    for dv, du in STEPS:
        a = index[0:h - dv, max(-du, 0):w - max(du, 0)].ravel()
        b = index[dv:h, max(du, 0):w - max(-du, 0)].ravel()
        weight = 0.5 * (flat[a] + flat[b]) * np.hypot(dv, du)
        rows += [a, b]
        cols += [b, a]
        weights += [weight, weight]
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(h * w, h * w)).tocsr()
    source = int(round(start[1])) * w + int(round(start[0]))
    target = int(round(goal[1])) * w + int(round(goal[0]))
    _, predecessors = dijkstra(graph, indices=source, return_predecessors=True)
    path = [target]
    while path[-1] != source:
        previous = predecessors[path[-1]]
        if previous < 0:
            raise ValueError("no path between the ends")
        path.append(previous)
    path = np.array(path[::-1])
    return np.column_stack([path % w, path // w]).astype(float)


def cross_sections(p: np.ndarray, points: np.ndarray, reach: float = REACH,
                   step: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point of a polyline (N, 2): the offset of the middle of its cross-section (the
    run of cable-like pixels, p < 0.5, along the normal through it), that run's width
    (0 where the point itself is not cable-like, inf where the run reaches ``reach``),
    and the unit normals (N, 2)."""
    tangent = np.gradient(points, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True) + 1e-12
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    t = np.arange(-reach, reach + step / 2, step)
    xy = (points[:, None, :] + t[None, :, None] * normal[:, None, :]).astype(np.float32)
    inside = cv2.remap(p.astype(np.float32), xy[..., 0], xy[..., 1], cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=1.0) < 0.5
    mid, last = len(t) // 2, len(t) - 1
    # The run through the middle: the first outside sample on either side of it.
    below = mid - np.argmax(~inside[:, mid::-1], axis=1)
    above = mid + np.argmax(~inside[:, mid:], axis=1)
    below = np.where(inside[:, :mid + 1].all(axis=1), -1, below)
    above = np.where(inside[:, mid:].all(axis=1), last + 1, above)
    start, stop = t[np.clip(below + 1, 0, last)], t[np.clip(above - 1, 0, last)]
    width = np.where(inside[:, mid], stop - start + step, 0.0)
    width = np.where(inside[:, mid] & ((below < 0) | (above > last)), np.inf, width)
    return np.where(inside[:, mid], 0.5 * (start + stop), 0.0), width, normal


def side_contrast(p: np.ndarray, points: np.ndarray) -> float:
    """The median over ``points`` of how much more background-like (p) the cable's more
    background-like side is than the point itself, 4 px beyond half the cable's median
    width (the cross-sections at ``points``)."""
    _, width, normal = cross_sections(p, points)
    plain = np.isfinite(width) & (width > 0)
    half = 0.5 * float(np.median(width[plain])) if plain.any() else 0.0
    image = p.astype(np.float32)

    def sampled(xy):
        xy = xy.astype(np.float32).reshape(1, -1, 2)
        return cv2.remap(image, xy[..., 0], xy[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)[0]

    sides = np.maximum(sampled(points + (half + 4.0) * normal),
                       sampled(points - (half + 4.0) * normal))
    return float(np.median(sides - sampled(points)))


def centred(p: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The polyline moved to the middle of the cable where its cross-section is plain
    (ends kept: they are the known ends), resampled to as many points again."""
    offset, width, normal = cross_sections(p, points)
    plain = np.isfinite(width) & (width > 0)
    if not plain.any():
        return points
    plain &= width <= CROSS_SECTION_SPREAD * np.median(width[plain])
    plain[[0, -1]] = False
    moved = points + np.where(plain, offset, 0.0)[:, None] * normal
    return resample_polyline(moved, len(points), closed=False)


def geodesic_centre_line(rgb: np.ndarray, ends: np.ndarray, num_samples: int,
                         roi: np.ndarray | None = None, margin: int = 60,
                         background_limit: float = 0.05, roi_dilation: int = 15
                         ) -> tuple[np.ndarray, ExtractionStatus, np.ndarray | None]:
    """The centre line c (2K,) from ``ends`` = [u0, v0, u1, v1], a status, and the
    region of interest for the next frame (the dilated path). The search window is the
    ROI's bounding box when given, else the ends' bounding box grown by ``margin`` px
    and by half the distance between the ends (a cable bends away from its chord)."""
    nothing = np.full(2 * num_samples, np.nan)
    if not np.all(np.isfinite(ends)):
        return nothing, ExtractionStatus.OBJECT_LOST, roi
    ends = np.asarray(ends, dtype=float).reshape(2, 2)
    h, w = rgb.shape[:2]
    if np.any(ends < 0) or np.any(ends >= [w, h]):
        return nothing, ExtractionStatus.CONTOUR_REJECTED, roi
    if roi is not None and np.any(roi):
        v, u = np.nonzero(roi)
        box = np.array([u.min(), v.min(), u.max() + 1, v.max() + 1])
        box = np.concatenate([np.minimum(box[:2], ends.min(axis=0).astype(int)),
                              np.maximum(box[2:], ends.max(axis=0).astype(int) + 1)])
    else:
        grow = margin + 0.5 * np.linalg.norm(ends[1] - ends[0])
        box = np.concatenate([ends.min(axis=0) - grow, ends.max(axis=0) + grow]).astype(int)
    u0, v0 = max(box[0], 0), max(box[1], 0)
    u1, v1 = min(box[2], w), min(box[3], h)
    p = unlikeness(rgb[v0:v1, u0:u1], ends - [u0, v0])
    if p is None:
        return nothing, ExtractionStatus.OBJECT_LOST, roi
    try:
        path = cheapest_path(FLOOR + p**2, ends[0] - [u0, v0], ends[1] - [u0, v0])
    except ValueError:
        return nothing, ExtractionStatus.CONTOUR_REJECTED, roi
    along = p[path[:, 1].astype(int), path[:, 0].astype(int)]
    if np.mean(along > 0.5) > background_limit:
        return nothing, ExtractionStatus.CONTOUR_REJECTED, roi
    centre = centred(p, resample_polyline(path, num_samples, closed=False))
    if side_contrast(p, centre) < MIN_SIDE_CONTRAST:
        return nothing, ExtractionStatus.CONTOUR_REJECTED, roi
    centre += [u0, v0]
    path += [u0, v0]
    mask = np.zeros((h, w), np.uint8)
    cv2.polylines(mask, [np.round(path).astype(np.int32)], False, 255, 2 * roi_dilation + 1)
    return centre.ravel(), ExtractionStatus.OK, mask
