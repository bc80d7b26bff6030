"""Sub-pixel edges: a boundary traced through an object's pixels moved onto its edge in
the image (issue 27).

A real camera's pixel (and a supersampled render's, ``systems.supersampling``) blends the
object's colour and the background's where the edge crosses it, in proportion to how
much of the pixel each covers. Along a boundary point's normal the colour therefore goes
from the object's to the background's; projected onto the local object-to-background
difference (so that shading and a coloured background do not matter) it is the share of
background, 0 inside, 1 outside. Pixel area preserves integrals: the object's share
integrated along the profile is the length of the profile inside the object, so the edge
lies that far from the profile's inner end (exact for an edge along the pixel grid; the
half-way crossing of the interpolated profile is not: 0.08 px off for an edge 0.3 px
into a pixel). ``refine_boundary`` moves each point there; a point whose profile has too
little contrast or never crosses half-way keeps its pixel position. The normals come from
the boundary's tangent over several vertices: a pixel chain's own tangent is 0, 45 or 90
degrees.
"""

import cv2
import numpy as np

from systems.contour_sampling import signed_area

#: How far (px) along the normal the edge is looked for, either side of the pixel
#: boundary, and the profile's step (px).
EDGE_REACH, EDGE_STEP = 2.0, 0.25
#: The boundary's tangent at a vertex: over this many vertices either side.
TANGENT_HALF_WINDOW = 3
#: The least colour difference (0-255 units, Euclidean over R, G, B) between the profile's
#: ends for a crossing to be trusted.
MIN_CONTRAST = 20.0


def outward_normals(points: np.ndarray, closed: bool = True,
                    half_window: int = TANGENT_HALF_WINDOW) -> np.ndarray:
    """Unit normals (N, 2) of a polyline's vertices, from the chord over ``half_window``
    vertices either side (clamped at an open polyline's ends); a closed polygon's point
    out of it (either orientation), an open one's to the left of its direction of travel
    in image coordinates ((t_v, -t_u))."""
    points = np.asarray(points, dtype=float)
    n = len(points)
    if closed:
        ahead = np.roll(points, -half_window, axis=0)
        behind = np.roll(points, half_window, axis=0)
    else:
        index = np.arange(n)
        ahead = points[np.minimum(index + half_window, n - 1)]
        behind = points[np.maximum(index - half_window, 0)]
    return chord_normals(ahead, behind, points if closed else None)


def chord_normals(ahead: np.ndarray, behind: np.ndarray,
                  polygon: np.ndarray | None = None) -> np.ndarray:
    """Unit normals (N, 2) of the chords ``behind`` -> ``ahead`` ((t_v, -t_u), zero for a
    chord of no length), pointing out of ``polygon`` (a closed outline in the chords'
    order) when given."""
    tangent = ahead - behind
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    if polygon is not None and signed_area(polygon) < 0:
        normal = -normal
    return normal


def edge_offsets(image: np.ndarray, points: np.ndarray, normals: np.ndarray,
                 reach=EDGE_REACH, step: float = EDGE_STEP,
                 min_contrast: float = MIN_CONTRAST) -> np.ndarray:
    """Per point, the offset t (px) along its unit normal (from the object outwards) of
    the edge between the profile's inner end (t = -``reach``) and its outer end
    (t = +``reach``): -reach plus the object's share integrated over the profile (the
    background's share: the colour projected onto outer - inner, clipped to [0, 1]); NaN
    where the ends differ by less than ``min_contrast`` or the share never crosses 1/2.
    ``reach``: a number, or one per point (a thin object's inner end must stay in it)."""
    points = np.asarray(points, dtype=float)
    n = len(points)
    reach = np.broadcast_to(np.asarray(reach, dtype=float), (n,))
    fractions = np.arange(-1.0, 1.0 + 1e-9, step / float(np.max(reach, initial=1.0)))
    offsets = reach[:, None] * fractions[None, :]  # (N, T)
    where = points[:, None, :] + offsets[..., None] * normals[:, None, :]
    colour = cv2.remap(np.ascontiguousarray(image[..., :3], dtype=np.float32),
                       where[..., 0].astype(np.float32), where[..., 1].astype(np.float32),
                       cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # (N, T, 3)
    inner, outer = colour[:, :1], colour[:, -1:]
    difference = outer - inner
    contrast2 = np.sum(difference ** 2, axis=2)  # (N, 1)
    share = np.sum((colour - inner) * difference, axis=2) / np.maximum(contrast2, 1e-12)
    above = share >= 0.5
    crosses = np.any(above[:, 1:] & ~above[:, :-1], axis=1)  # rises through 1/2
    inside = 1.0 - np.clip(share, 0.0, 1.0)
    steps = np.diff(offsets, axis=1)
    length_inside = np.sum(0.5 * (inside[:, 1:] + inside[:, :-1]) * steps, axis=1)
    trusted = crosses & (contrast2[:, 0] >= min_contrast ** 2)
    return np.where(trusted, offsets[:, 0] + length_inside, np.nan)


def refine_boundary(image: np.ndarray, points: np.ndarray, closed: bool = True,
                    reach=EDGE_REACH) -> np.ndarray:
    """``points`` (N, 2, a boundary traced through the object's pixels, on its outside
    when open polylines' normals point out: see ``outward_normals``) moved along their
    normals onto the image's edge (``edge_offsets``); a point without a trusted edge
    stays."""
    points = np.asarray(points, dtype=float)
    if len(points) < 3:
        return points
    normals = outward_normals(points, closed)
    offsets = np.nan_to_num(edge_offsets(image, points, normals, reach), nan=0.0)
    return points + offsets[:, None] * normals
