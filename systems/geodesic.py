"""A cable's centre line as the cheapest path between its two known ends.

The cost of a pixel is how unlike the cable it is (the colour model of
``systems.segmentation``: Lab distance to the cable's colour against the local
background's, p = d_obj / (d_obj + d_bg) in [0, 1]); the path that minimises the summed
cost from one end to the other (Dijkstra on the 8-connected pixel grid, within a window
around the ends) follows the cable through breaks in its colour (highlights, shading)
and across other cables, where a mask would be cut. It is the centre line: resampled by
Algorithm 2 to K points. Honest status: ``contour_rejected`` when more than
``background_limit`` of the path runs through background-like pixels (p > 0.5): the
path had to leave the cable (it is hidden, or the ends are not its ends).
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
    path += [u0, v0]
    centre = resample_polyline(path, num_samples, closed=False)
    mask = np.zeros((h, w), np.uint8)
    cv2.polylines(mask, [np.round(path).astype(np.int32)], False, 255, 2 * roi_dilation + 1)
    return centre.ravel(), ExtractionStatus.OK, mask
