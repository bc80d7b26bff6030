"""Segmentation of the object in a colour image, chosen per scenario, and the choice of
the blob that is the object (pure numpy / OpenCV functions).

Modes (``Segmentation.parse``):

* ``dark``: dark, colourless pixels (HSV value <= 60, saturation <= 80): a black cable
  on a light table under flat light (our renders);
* ``bright``: bright, colourless pixels (value >= 190, saturation <= 60);
* ``hsv:H1,S1,V1,H2,S2,V2``: an HSV range (OpenCV units; H1 > H2 wraps through red);
* ``auto``: a colour model learnt from the image itself: the object's colour is sampled
  at its known points (the cable's ends, the grasp point), the local background around
  them; every pixel is kept when it is closer (CIE Lab) to the object's colour than to
  the background's, with the threshold between the two found by Otsu's method on the
  distances in the search region. Real lighting (gradients, highlights, textured
  tables) is the design case.

``component_through`` keeps the connected component that reaches every known point
(never simply the largest): a piece cut off by a crossing cable, or a dark table edge,
is not the object.
"""

from dataclasses import dataclass

import cv2
import numpy as np

MODES = ("dark", "bright", "hsv", "auto")


@dataclass(frozen=True)
class Segmentation:
    mode: str  # one of MODES
    low: tuple = (0, 0, 0)  # hsv mode: HSV low and high
    high: tuple = (180, 255, 255)

    @staticmethod
    def parse(text: str) -> "Segmentation":
        """``dark``, ``bright``, ``auto`` or ``hsv:H1,S1,V1,H2,S2,V2``; one-line error."""
        if text in ("dark", "bright", "auto"):
            return Segmentation(text)
        if text.startswith("hsv:"):
            try:
                values = [int(v) for v in text[4:].split(",")]
            except ValueError:
                values = []
            if len(values) == 6 and 0 <= min(values) and max(values[0], values[3]) <= 180 \
                    and max(values) <= 255:
                return Segmentation("hsv", tuple(values[:3]), tuple(values[3:]))
        raise ValueError(f"segmentation must be dark, bright, auto or hsv:H1,S1,V1,H2,S2,V2 "
                         f"(H in 0..180, S and V in 0..255), got {text!r}")


def hsv_range_mask(hsv: np.ndarray, low, high) -> np.ndarray:
    """uint8 mask of an HSV range; a hue range with low > high wraps through 180 (red)."""
    low, high = np.array(low, np.uint8), np.array(high, np.uint8)
    if low[0] <= high[0]:
        return cv2.inRange(hsv, low, high)
    upper = cv2.inRange(hsv, low, np.array([180, high[1], high[2]], np.uint8))
    lower = cv2.inRange(hsv, np.array([0, low[1], low[2]], np.uint8), high)
    return upper | lower


def _disc_samples(image: np.ndarray, points: np.ndarray, inner: float, outer: float):
    """Pixels of ``image`` within the annuli inner <= r <= outer around ``points``."""
    h, w = image.shape[:2]
    v, u = np.mgrid[0:h, 0:w]
    near = np.zeros((h, w), bool)
    for pu, pv in points:
        r2 = (u - pu) ** 2 + (v - pv) ** 2
        near |= (r2 >= inner**2) & (r2 <= outer**2)
    return image[near]


def as_rgb(image: np.ndarray) -> np.ndarray:
    """A contiguous RGB copy of an RGB or RGBA image (a camera's ``ImageRgba8U`` data):
    OpenCV's conversion, ~50x faster than copying the strided RGB channels."""
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGBA2RGB)
    return np.ascontiguousarray(image[:, :, :3])


def colour_distances(rgb: np.ndarray, known_points: np.ndarray, object_radius: float = 2.5,
                     background: tuple = (14.0, 24.0)) -> tuple[np.ndarray, np.ndarray] | None:
    """Per pixel, the CIE Lab distances to the object's colour (sampled at its known
    points) and to the local background's (an annulus around them), or None when
    nothing could be sampled."""
    lab = cv2.cvtColor(as_rgb(rgb), cv2.COLOR_RGB2LAB).astype(float)
    points = np.asarray(known_points, dtype=float).reshape(-1, 2)
    inside = _disc_samples(lab, points, 0.0, object_radius)
    around = _disc_samples(lab, points, *background)
    if len(inside) == 0 or len(around) == 0:
        return None
    colour = np.median(inside, axis=0)
    # The background around the ends: the samples less like the object (the annulus may
    # cross the object itself).
    distance_around = np.linalg.norm(around - colour, axis=1)
    backdrop = np.median(around[distance_around >= np.median(distance_around)], axis=0)
    return np.linalg.norm(lab - colour, axis=2), np.linalg.norm(lab - backdrop, axis=2)


def auto_mask(rgb: np.ndarray, known_points: np.ndarray, region: np.ndarray | None
              ) -> np.ndarray:
    """The object's pixels from a colour model learnt at its known points (see the
    module's docstring); ``region`` (uint8 mask) limits the threshold's statistics."""
    distances = colour_distances(rgb, known_points)
    if distances is None:
        return np.zeros(rgb.shape[:2], np.uint8)
    to_object, to_backdrop = distances
    score = to_object - to_backdrop  # < 0: more like the object
    statistics = score if region is None else score[region > 0]
    if statistics.size == 0:
        return np.zeros(rgb.shape[:2], np.uint8)
    span = np.percentile(statistics, [1, 99])
    scaled = np.clip((statistics - span[0]) / max(span[1] - span[0], 1e-9) * 255, 0, 255)
    threshold, _ = cv2.threshold(scaled.astype(np.uint8).reshape(-1, 1), 0, 255,
                                 cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    cut = min(span[0] + threshold / 255.0 * (span[1] - span[0]), 0.0)
    return np.where(score < cut, 255, 0).astype(np.uint8)


def segment(rgb: np.ndarray, segmentation: Segmentation, known_points: np.ndarray,
            region: np.ndarray | None = None) -> np.ndarray:
    """Binary mask (uint8 0 / 255) of the object, within ``region`` when given, after a
    3 x 3 opening (speckle)."""
    hsv = cv2.cvtColor(as_rgb(rgb), cv2.COLOR_RGB2HSV)
    if segmentation.mode == "dark":
        mask = np.where((hsv[:, :, 2] <= 60) & (hsv[:, :, 1] <= 80), 255, 0).astype(np.uint8)
    elif segmentation.mode == "bright":
        mask = np.where((hsv[:, :, 2] >= 190) & (hsv[:, :, 1] <= 60), 255, 0).astype(np.uint8)
    elif segmentation.mode == "hsv":
        mask = hsv_range_mask(hsv, segmentation.low, segmentation.high)
    else:
        mask = auto_mask(rgb, known_points, region)
    if region is not None:
        mask &= region
    return cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))


def component_through(mask: np.ndarray, points: np.ndarray,
                      tolerances) -> tuple[np.ndarray | None, list[int]]:
    """The connected component (8-connected) that comes within ``tolerances[j]`` px of
    every point j, as a uint8 mask, or None; and per point the label of the nearest
    component within its tolerance (0: none), to say what went wrong."""
    count, labels = cv2.connectedComponents(mask, connectivity=8)
    if count < 2:
        return None, [0] * len(points)
    h, w = mask.shape
    reached = []
    for (pu, pv), tolerance in zip(np.asarray(points, dtype=float).reshape(-1, 2),
                                   tolerances, strict=True):
        r = int(np.ceil(tolerance))
        u0, v0 = int(round(pu)), int(round(pv))
        window = labels[max(v0 - r, 0):min(v0 + r + 1, h), max(u0 - r, 0):min(u0 + r + 1, w)]
        if window.size == 0:
            reached.append(0)
            continue
        vv, uu = np.nonzero(window)
        if len(vv) == 0:
            reached.append(0)
            continue
        d = np.hypot(uu + max(u0 - r, 0) - pu, vv + max(v0 - r, 0) - pv)
        best = int(np.argmin(d))
        reached.append(int(window[vv[best], uu[best]]) if d[best] <= tolerance else 0)
    if reached[0] == 0 or any(label != reached[0] for label in reached):
        return None, reached
    return np.where(labels == reached[0], 255, 0).astype(np.uint8), reached
