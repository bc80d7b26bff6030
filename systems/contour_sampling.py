"""Image-space contour sampling shared by every sensor (paper Sect. 6.1, Algorithm 2).

Both the exact projected-contour sensor and the vision pipeline produce their
contour with these functions, from an image-space outline: so they agree on what
"sample j" means, and the projected sensor is a fair ground truth for the vision.

* ``resample_polyline``: Algorithm 2, uniform spacing along the polyline, exactly
  K points. Computed by cumulative arc-length interpolation, which gives the
  same points as the paper's incremental walk (spacing mu = L / K around a
  closed contour). For an open contour the spacing is L / (K - 1) so that both
  known ends (clamp and gripper) are samples.
* ``order_closed_contour``: the paper's ordering of a closed contour: start where
  the ray from the grasp point through the centroid leaves the outline, then go
  clockwise in the image (so symmetric objects are not ambiguous).
"""

import numpy as np


def resample_polyline(points: np.ndarray, num_samples: int, closed: bool) -> np.ndarray:
    """Exactly K points uniformly spaced by arc length along an ordered polyline (N, 2).

    Raises ValueError for fewer than 2 points, non-finite points, or zero length.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] != 2:
        raise ValueError(f"a contour polyline needs at least 2 points (N, 2), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError("the contour polyline has NaN or infinite points")
    if num_samples < 2:
        raise ValueError(f"need at least 2 samples, got {num_samples}")
    path = np.vstack([points, points[:1]]) if closed else points
    cumulative = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0),
                                                                 axis=1))])
    length = cumulative[-1]
    if length <= 1e-12:
        raise ValueError("the contour polyline has zero length (all points coincide)")
    if closed:
        s = length * np.arange(num_samples) / num_samples
    else:
        s = np.linspace(0.0, length, num_samples)
    return np.column_stack([np.interp(s, cumulative, path[:, 0]),
                            np.interp(s, cumulative, path[:, 1])])


def signed_area(polygon: np.ndarray) -> float:
    """Shoelace area in the coordinates given (positive: counter-clockwise if y is up)."""
    v = np.asarray(polygon, dtype=float)
    w = np.roll(v, -1, axis=0)
    return 0.5 * float(np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))


def polygon_centroid(polygon: np.ndarray) -> np.ndarray:
    """Area centroid of a simple polygon."""
    v = np.asarray(polygon, dtype=float)
    w = np.roll(v, -1, axis=0)
    cross = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    area = 0.5 * np.sum(cross)
    if abs(area) < 1e-12:
        raise ValueError("the outline encloses no area")
    return np.sum((v + w) * cross[:, None], axis=0) / (6.0 * area)


def _ray_exit(polygon: np.ndarray, origin: np.ndarray, direction: np.ndarray,
              t_min: float) -> tuple[int, float]:
    """(edge index, fraction along it) of the first crossing of the ray
    origin + t direction (t >= t_min) with the closed polygon."""
    a = polygon
    e = np.roll(polygon, -1, axis=0) - polygon
    # Solve origin + t d = a + u e for every edge at once (2x2 systems by Cramer's rule).
    det = direction[0] * (-e[:, 1]) - direction[1] * (-e[:, 0])
    rhs = a - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rhs[:, 0] * (-e[:, 1]) - rhs[:, 1] * (-e[:, 0])) / det
        u = (direction[0] * rhs[:, 1] - direction[1] * rhs[:, 0]) / det
    valid = (np.abs(det) > 1e-12) & (t >= t_min - 1e-9) & (u >= -1e-9) & (u <= 1 + 1e-9)
    if not np.any(valid):
        raise ValueError("the ray from the grasp point through the centroid never leaves "
                         "the outline")
    j = int(np.flatnonzero(valid)[np.argmin(t[valid])])
    return j, float(np.clip(u[j], 0.0, 1.0))


def order_closed_contour(polygon: np.ndarray, grasp_point: np.ndarray) -> np.ndarray:
    """The closed outline (image pixels, u right, v down) re-ordered as the paper does:
    clockwise on screen, starting where the ray grasp point -> centroid exits it."""
    polygon = np.asarray(polygon, dtype=float)
    if polygon.shape[0] < 3:
        raise ValueError("a closed outline needs at least 3 points")
    # On screen (v down), clockwise is a positive shoelace area in (u, v).
    if signed_area(polygon) < 0:
        polygon = polygon[::-1]
    centroid = polygon_centroid(polygon)
    grasp_point = np.asarray(grasp_point, dtype=float)
    direction = centroid - grasp_point
    norm = np.linalg.norm(direction)
    direction = np.array([1.0, 0.0]) if norm < 1e-9 else direction / norm
    t_centroid = float(np.dot(centroid - grasp_point, direction))
    edge, fraction = _ray_exit(polygon, grasp_point, direction, t_centroid)
    start = polygon[edge] + fraction * (polygon[(edge + 1) % len(polygon)] - polygon[edge])
    return np.vstack([start, polygon[edge + 1:], polygon[:edge + 1]])


START_RULES = ("ray", "harmonic")


def _start_at(polygon: np.ndarray, arc_length: float) -> np.ndarray:
    """The closed polygon re-ordered to start at ``arc_length`` along it."""
    edges = np.linalg.norm(np.roll(polygon, -1, axis=0) - polygon, axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(edges)])
    s = arc_length % cumulative[-1]
    edge = min(int(np.searchsorted(cumulative, s, side="right")) - 1, len(polygon) - 1)
    fraction = (s - cumulative[edge]) / max(edges[edge], 1e-12)
    start = polygon[edge] + fraction * (polygon[(edge + 1) % len(polygon)] - polygon[edge])
    return np.vstack([start, polygon[edge + 1:], polygon[:edge + 1]])


def harmonic_start(polygon: np.ndarray, grasp_point: np.ndarray,
                   dense: int = 2048) -> np.ndarray:
    """The outline ordered as ``order_closed_contour`` (clockwise on screen), but starting
    where its first Fourier harmonic points along grasp point -> centroid: for a circle
    exactly the paper's start (the ray's exit), for any outline a start that moves
    smoothly with the outline and the grasp point (the paper's ray exit jumps along an
    edge when the ray passes near a corner), attached to the object (rotating both
    rotates the start with them)."""
    ordered = order_closed_contour(polygon, grasp_point)
    points = resample_polyline(ordered, dense, closed=True)
    centroid = polygon_centroid(ordered)
    z = (points[:, 0] - centroid[0]) + 1j * (points[:, 1] - centroid[1])
    phase = np.exp(2j * np.pi * np.arange(dense) / dense)
    harmonics = {m: np.mean(z * phase ** (-m)) for m in (1, -1)}
    m = max(harmonics, key=lambda key: abs(harmonics[key]))
    direction = centroid - np.asarray(grasp_point, dtype=float)
    if not (abs(harmonics[m]) > 1e-9 and np.linalg.norm(direction) > 1e-9):
        return ordered
    # Starting Delta samples later multiplies the m-th harmonic by e^{2 pi i m Delta / N}.
    turn = (np.arctan2(direction[1], direction[0]) - np.angle(harmonics[m])) / m
    perimeter = float(np.sum(np.linalg.norm(np.roll(ordered, -1, axis=0) - ordered, axis=1)))
    return _start_at(ordered, (turn / (2 * np.pi)) % 1.0 * perimeter)


def closed_contour_samples(polygon: np.ndarray, grasp_point: np.ndarray,
                           num_samples: int, start_rule: str = "ray") -> np.ndarray:
    """The contour vector c (2K,) of a closed outline: ordered (``start_rule``: the
    paper's ``ray`` or the smooth ``harmonic`` start), then Algorithm 2."""
    if start_rule not in START_RULES:
        raise ValueError(f"start rule must be one of {START_RULES}, got {start_rule!r}")
    ordered = order_closed_contour(polygon, grasp_point) if start_rule == "ray" else \
        harmonic_start(polygon, grasp_point)
    return resample_polyline(ordered, num_samples, closed=True).ravel()


def open_contour_samples(polyline: np.ndarray, num_samples: int) -> np.ndarray:
    """The contour vector c (2K,) of an open outline, first point first: Algorithm 2."""
    return resample_polyline(polyline, num_samples, closed=False).ravel()
