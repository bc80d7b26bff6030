"""Which part of a camera's outline is the object's and which an occluder's (issue 27).

Where something in front of the object (a bar, the robot's tool) covers part of it, the
segmented blob's boundary runs along the occluder's edge: points of no edge of the
object. With a depth image they show themselves: just outside the boundary the depth is
nearer than every depth of the object's own pixels just inside it
(``hidden_outline_points``, a depth discontinuity toward the camera; the image border
hides too). The contour is then sampled, as always, by arc length along the whole
outline, but the object's outline there is unknown: each hidden stretch is filled from a
remembered outline moved onto this frame's seen stretches by a homography (point to line,
``registered``: what the seen stretches leave open, such as a hidden end's place along
its sides, is the remembered outline's moved, turned and scaled, whatever the frames
before did; ``composite_outline``), and the samples that fall on a filled stretch are
hidden (NaN: ``systems.occlusion`` fills them from the servo's window). The remembered
outline is the last one seen whole and, where the run's target outline is known
(``TargetOutline``: the same camera's, recorded with the target contour), the target's:
the nearer the target, the nearer the truth, and at the target the seen samples are the
target's. The arc length and the ordering's start come out as the whole outline's, up
to the object's change since that outline along the hidden stretch; with no memory the
hidden stretch is the occluder's edge itself (its samples hidden, the others shifted by
the difference in length: the first frame only).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import AbstractParameterIndex
from pydrake.systems.sensors import ImageDepth32F
from scipy.spatial import cKDTree

from systems.contour_depth import bilinear_depths
from systems.contour_extractor import (
    _Extractor,
    blob_contours,
    checked_edges,
    offset_outline,
)
from systems.contour_sampling import closed_contour_samples
from systems.image_stage import ExtractionStatus, segment_hsv
from systems.subpixel import outward_normals, refine_boundary

#: px either side of the boundary the depths are compared at.
HIDE_REACH = 3.0
#: m nearer outside than inside: a depth discontinuity toward the camera (an occluder).
HIDE_MARGIN = 0.01
#: outline points (about 1 px apart) a hidden stretch grows by at each end (the blend of
#: the occluder's edge with the object's at the corner).
HIDE_GROW = 3
#: px from the image border within which an outline point is the border's, not the object's.
BORDER_PX = 1.5
#: The smallest piece (px) of the object an occluder may leave apart, and the fewest
#: outline points (about 1 px apart) a seen stretch must have to count.
MIN_PIECE_AREA = 20.0
MIN_RUN_POINTS = 5
#: Gauss-Newton iterations of the registration of the last whole outline onto this frame's.
REGISTRATION_ITERATIONS = 10
#: The price of an outline's departure from a similarity of the one remembered, against
#: the seen points' distances (per point): small, so that whatever they see they decide.
REGISTRATION_DAMPING = 1e-2
#: px (RMS over the seen points) the registered outline may miss them by: beyond, the
#: outline seen is not the one remembered, moved (a face of the object lost to the
#: segmentation, a blob that is not the object's).
REGISTRATION_TOLERANCE = 1.0


def hidden_outline_points(outline: np.ndarray, depth_image: np.ndarray, near: float,
                          far: float, mask: np.ndarray | None = None,
                          reach: float = HIDE_REACH, margin: float = HIDE_MARGIN,
                          grow: int = HIDE_GROW) -> np.ndarray:
    """Which points of a closed outline (N x 2, px, about 1 px apart) are an occluder's
    edge or the image border's: the depth ``reach`` px outside more than ``margin`` nearer
    than each of the object's own depths there (those ``reach`` and 2 ``reach`` px inside
    continued out to it, a line; the one ``reach`` inside; the one a pixel inside), say.
    With the object's ``mask`` (its segmented pixels) a depth inside is read from those
    pixels only and one outside from the others (a thin blob, a plate seen edge on, ends
    within ``reach``: what lies beyond it is not its surface); a point with no object
    depth inside tells nothing (seen)."""
    outline = np.asarray(outline, dtype=float)
    image = np.asarray(depth_image, dtype=float).reshape(depth_image.shape[0],
                                                          depth_image.shape[1])
    normals = outward_normals(outline, True, half_window=2)

    def depths(points: np.ndarray, of_object: bool) -> np.ndarray:
        return bilinear_depths(image, points, near, far) if mask is None else \
            _masked_depths(image, mask, points, near, far, of_object)

    outside = depths(outline + reach * normals, False)
    inside = depths(outline - reach * normals, True)
    deeper = depths(outline - 2 * reach * normals, True)
    # The object's surface continued outwards (a steep face changes depth fast across
    # the image), the depths inside and the one a pixel in: what the depth outside must
    # be nearer than, every one of them (a thin blob's mask may take in a pixel of what
    # is behind it).
    estimates = np.stack([3 * inside - 2 * deeper, inside, depths(outline - normals, True)])
    nearest = np.min(np.where(np.isfinite(estimates), estimates, np.inf), axis=0)
    with np.errstate(invalid="ignore"):
        hidden = np.isfinite(nearest) & (nearest - outside > margin)
    height, width = image.shape
    hidden |= (outline[:, 0] < BORDER_PX) | (outline[:, 1] < BORDER_PX) | \
        (outline[:, 0] > width - 1 - BORDER_PX) | (outline[:, 1] > height - 1 - BORDER_PX)
    if grow and hidden.any() and not hidden.all():
        grown = hidden.copy()
        for shift in range(1, grow + 1):
            grown |= np.roll(hidden, shift) | np.roll(hidden, -shift)
        hidden = grown
    return hidden


def _masked_depths(image: np.ndarray, mask: np.ndarray, points: np.ndarray, near: float,
                   far: float, of_object: bool) -> np.ndarray:
    """``bilinear_depths`` at ``points`` (N x 2), NaN unless the four pixels around each
    are all the object's (``of_object``: in ``mask``) or all not."""
    height, width = mask.shape
    u0 = np.clip(np.floor(points[:, 0]).astype(int), 0, width - 2)
    v0 = np.clip(np.floor(points[:, 1]).astype(int), 0, height - 2)
    alike = np.ones(len(points), bool)
    for du, dv in ((0, 0), (1, 0), (0, 1), (1, 1)):
        alike &= mask[v0 + dv, u0 + du] == of_object
    return np.where(alike, bilinear_depths(image, points, near, far), np.nan)


def blob_outlines(mask: np.ndarray, min_area: float, min_piece: float = MIN_PIECE_AREA
                  ) -> list[np.ndarray]:
    """The outer boundaries (each N x 2, px, on the object's edge: ``offset_outline``) of
    the mask's blobs of at least ``min_piece`` px, the largest first; none unless the
    largest has ``min_area`` (an occluder may cut the object in pieces)."""
    return [offset_outline(points, 0.5) for points in blob_contours(mask, min_area, min_piece)]


def seen_runs(outline: np.ndarray, hidden: np.ndarray,
              min_points: int = MIN_RUN_POINTS) -> list[np.ndarray]:
    """The stretches of a closed outline not ``hidden`` (in order along it), each of at
    least ``min_points`` points."""
    n = len(outline)
    if not hidden.any():
        return [outline]
    start = int(np.argmax(hidden))  # a hidden point: every seen run begins after it
    order = np.roll(np.arange(n), -start)
    runs, current = [], []
    for index in order:
        if hidden[index]:
            if len(current) >= min_points:
                runs.append(outline[current])
            current = []
        else:
            current.append(index)
    if len(current) >= min_points:
        runs.append(outline[current])
    return runs


def _homography(parameters: np.ndarray) -> np.ndarray:
    return np.append(parameters, 1.0).reshape(3, 3)


def _mapped(parameters: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``points`` (N x 2) through the homography of ``parameters`` (its 8 first entries,
    the last 1), and the Jacobian of the result by them (N x 2 x 8)."""
    h = parameters
    x, y = points[:, 0], points[:, 1]
    w = h[6] * x + h[7] * y + 1.0
    u = (h[0] * x + h[1] * y + h[2]) / w
    v = (h[3] * x + h[4] * y + h[5]) / w
    one, zero = np.ones_like(x), np.zeros_like(x)
    du = np.stack([x, y, one, zero, zero, zero, -u * x, -u * y], axis=1) / w[:, None]
    dv = np.stack([zero, zero, zero, x, y, one, -v * x, -v * y], axis=1) / w[:, None]
    return np.column_stack([u, v]), np.stack([du, dv], axis=1)


def homography_between(source: np.ndarray, target: np.ndarray) -> np.ndarray | None:
    """The homography (3 x 3) that moves the points ``source`` (N x 2, N >= 4) onto their
    counterparts ``target`` best (the normalised direct linear transform, algebraic least
    squares); None when they do not determine one (too few, collinear, not finite)."""
    source, target = np.asarray(source, dtype=float), np.asarray(target, dtype=float)
    if len(source) < 4 or source.shape != target.shape or not (
            np.all(np.isfinite(source)) and np.all(np.isfinite(target))):
        return None

    def normalising(points):
        centre = points.mean(axis=0)
        spread = np.mean(np.linalg.norm(points - centre, axis=1))
        if spread < 1e-9:
            return None
        scale = np.sqrt(2.0) / spread
        return np.array([[scale, 0.0, -scale * centre[0]], [0.0, scale, -scale * centre[1]],
                         [0.0, 0.0, 1.0]])

    from_source, from_target = normalising(source), normalising(target)
    if from_source is None or from_target is None:
        return None
    a = source @ from_source[:2, :2].T + from_source[:2, 2]
    b = target @ from_target[:2, :2].T + from_target[:2, 2]
    one, zero = np.ones(len(a)), np.zeros(len(a))
    rows = np.vstack([
        np.column_stack([a, one, zero, zero, zero, -b[:, :1] * a, -b[:, 0]]),
        np.column_stack([zero, zero, zero, a, one, -b[:, 1:] * a, -b[:, 1]])])
    singular_values, vectors = np.linalg.svd(rows)[1:]
    if singular_values[-2] < 1e-9 * singular_values[0]:
        return None  # a family of homographies fits (collinear points)
    homography = np.linalg.inv(from_target) @ vectors[-1].reshape(3, 3) @ from_source
    return None if abs(homography[2, 2]) < 1e-12 else homography / homography[2, 2]


def _shape_penalty(size: float) -> np.ndarray:
    """The quadratic form (8 x 8) of a homography's parameters (``_mapped``'s) that
    measures how far it is from a similarity (a move, turn and uniform scale in the
    image): its linear part's anisotropic half (stretch and shear, px over an outline of
    ``size`` px) and its perspective."""
    rows = np.zeros((4, 8))
    rows[0, [0, 4]] = 0.5 * size, -0.5 * size
    rows[1, [1, 3]] = 0.5 * size, 0.5 * size
    rows[2, 6] = rows[3, 7] = size**2
    return rows.T @ rows


def registered(reference: np.ndarray, seen: np.ndarray, homography: np.ndarray,
               iterations: int = REGISTRATION_ITERATIONS) -> np.ndarray | None:
    """The homography (3 x 3) that moves ``reference`` (the last outline seen whole,
    N x 2) onto this frame's ``seen`` points (M x 2) best, from ``homography`` (the last
    frame's: where the iterations start): Gauss-Newton on each seen point's distance to
    the moved outline along its normal there (point to line: a stretch slides along
    itself freely, so its ends and corners decide, at once), plus a small price on its
    departure from a similarity (``_shape_penalty``): what the seen points do not tell
    (a hidden end's place along the sides it ends) is the outline's as remembered, moved,
    turned and scaled, whatever the frames before did (no memory of the path: the same
    seen points, the same outline). A plane's outline moves exactly by a homography
    between two poses, others nearly. None when none fits (too few points, degenerate, or
    the seen points more than ``REGISTRATION_TOLERANCE`` off the moved outline)."""
    if len(seen) < 8 or abs(homography[2, 2]) < 1e-12:
        return None
    parameters = (homography / homography[2, 2]).ravel()[:8]
    penalty = REGISTRATION_DAMPING * len(seen) * _shape_penalty(
        float(np.mean(np.abs(reference))))
    for _ in range(iterations):
        moved, jacobian = _mapped(parameters, reference)
        if not np.all(np.isfinite(moved)):
            return None
        nearest = cKDTree(moved).query(seen)[1]
        normals = outward_normals(moved, True, half_window=2)[nearest]
        residual = np.sum(normals * (moved[nearest] - seen), axis=1)
        rows = np.einsum("nk,nkp->np", normals, jacobian[nearest])
        step = np.linalg.solve(rows.T @ rows + penalty,
                               -rows.T @ residual - penalty @ (parameters - _IDENTITY))
        parameters = parameters + step
        if np.max(np.abs(step[[2, 5]])) < 1e-6:
            break
    moved = _mapped(parameters, reference)[0]
    if not np.all(np.isfinite(moved)) or \
            np.sqrt(np.mean(cKDTree(moved).query(seen)[0] ** 2)) > REGISTRATION_TOLERANCE:
        return None  # the outline seen is not the one remembered, moved (e.g. a face lost)
    return _homography(parameters)


_IDENTITY = np.eye(3).ravel()[:8]


def _foot(outline: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, float]:
    """The point of a closed ``outline`` (N x 2) nearest ``point``, on one of the two
    segments at its nearest vertex, and where it is along the outline (a fractional
    vertex index)."""
    n = len(outline)
    nearest = int(np.argmin(np.linalg.norm(outline - point, axis=1)))
    best = None
    for first in (nearest - 1, nearest):
        a, b = outline[first % n], outline[(first + 1) % n]
        along = b - a
        share = float(np.clip(np.dot(point - a, along) / max(np.dot(along, along), 1e-12),
                              0.0, 1.0))
        foot = a + share * along
        distance = float(np.linalg.norm(point - foot))
        if best is None or distance < best[0]:
            best = distance, foot, (first + share) % n
    return best[1], best[2]


def composite_outline(runs: list[np.ndarray], moved: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray] | None:
    """The object's whole outline: the seen ``runs`` (of any of its blobs) in the order
    the last whole outline, ``moved`` onto them (``registered``), passes them, each gap
    between two filled with that outline's stretch between them, from the foot of one
    run's end on it to the foot of the next one's start (not from vertex to vertex: the
    whole outline's length then follows a run's end as it moves, no pixel jumps); and
    which points are unseen. None when the runs do not follow it in order (more of them
    than it has room for, or one backwards)."""
    n = len(moved)
    placed = sorted(((int(np.argmin(np.linalg.norm(moved - run[0], axis=1))),
                      int(np.argmin(np.linalg.norm(moved - run[-1], axis=1))), run)
                     for run in runs), key=lambda item: item[0])
    spans = [(end - begin) % n for begin, end, _ in placed]
    if sum(spans) >= n:
        return None
    points, flags = [], []
    for k, (begin, _, run) in enumerate(placed):
        following, _, after = placed[(k + 1) % len(placed)]
        if len(placed) > 1 and spans[k] >= (following - begin) % n:
            return None  # this run's stretch overlaps the next one's
        points.append(run)
        flags.append(np.zeros(len(run), bool))
        (leave, at), (enter, to) = _foot(moved, run[-1]), _foot(moved, after[0])
        gap = (to - at) % n
        first = int(np.floor(at)) + 1
        inner = moved[(first + np.arange(max(int(np.ceil(at + gap)) - first, 0))) % n]
        if len(inner):
            points.append(_bridged(np.vstack([leave, inner, enter]), run[-1] - leave,
                                   after[0] - enter))
            flags.append(np.ones(len(inner), bool))
    return np.vstack(points), np.concatenate(flags)


def _bridged(stretch: np.ndarray, start_offset: np.ndarray, end_offset: np.ndarray
             ) -> np.ndarray:
    """The inner points of ``stretch`` (its ends the feet of two seen runs' ends on the
    moved outline) moved by offsets blended along it from ``start_offset`` to
    ``end_offset`` (each run's end less its foot): the stretch then leaves one run and
    joins the next where they end, no step across from the seen outline to the moved one
    (its length would count, a pixel's worth of the staircase's misfit at each end)."""
    lengths = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(stretch, axis=0),
                                                              axis=1))])
    share = (lengths / max(lengths[-1], 1e-12))[1:-1, None]
    return stretch[1:-1] + (1.0 - share) * start_offset + share * end_offset


def hidden_samples(samples: np.ndarray, points: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """Which samples (K x 2) lie on a stretch of the outline ``points`` that ``flags``
    marks unseen: the flag of the nearest outline point."""
    distances = np.linalg.norm(samples[:, None, :] - points[None, :, :], axis=2)
    return flags[np.argmin(distances, axis=1)]


def extract_occluded_contour(rgb: np.ndarray, depth_image: np.ndarray,
                             grasp_point: np.ndarray, num_samples: int, hsv_low, hsv_high,
                             depth_range, previous: tuple | None = None,
                             min_area: float = 200.0, start_rule: str = "ray",
                             edges: str = "pixel", target: TargetOutline | None = None):
    """The closed contour c (2K, its hidden samples NaN), a status, the memory of the
    object's outline (the next frame's ``previous``: the last outline seen whole and the
    homography that moves it onto this frame's; None: none, the memory kept as it was)
    and the share of samples hidden: ``extract_closed_contour``'s pipeline on every blob
    of the object's colour, allowed to touch the border, with the hidden stretches found
    and replaced (see the module). With the ``target``'s outline the hidden stretches are
    then filled from it instead (``_on_target``)."""
    nothing = np.full(2 * num_samples, np.nan)
    mask = segment_hsv(rgb, hsv_low, hsv_high)
    outlines = blob_outlines(mask, min_area)
    if not outlines or not np.all(np.isfinite(grasp_point)):
        return nothing, ExtractionStatus.OBJECT_LOST, None, float("nan")
    if edges == "subpixel":
        outlines = [refine_boundary(rgb, outline) for outline in outlines]
    hidden = [hidden_outline_points(outline, depth_image, *depth_range, mask > 0)
              for outline in outlines]
    composite = None
    if len(outlines) > 1 or hidden[0].any():
        runs = [run for outline, flags in zip(outlines, hidden, strict=True)
                for run in seen_runs(outline, flags)]
        if not runs:
            return nothing, ExtractionStatus.OBJECT_LOST, None, 1.0
        if previous is not None:
            homography = registered(previous[0], np.vstack(runs), previous[1])
            if homography is not None:
                moved = _mapped((homography / homography[2, 2]).ravel()[:8], previous[0])[0]
                composite = composite_outline(runs, moved)
        if composite is not None and target is not None:
            composite = _on_target(composite, runs, target, grasp_point, num_samples,
                                   start_rule) or composite
    if composite is None:  # the largest blob alone, its hidden stretches as they are
        composite = outlines[0], hidden[0]
        homography = None
    points, flags = composite
    # The next frame registers the last whole outline (no drift frame to frame).
    memory = (points, np.eye(3)) if not flags.any() else \
        None if homography is None else (previous[0], homography)
    try:
        samples = closed_contour_samples(points, grasp_point, num_samples, start_rule)
    except ValueError:  # an outline the ordering cannot start on (no ray exit)
        return nothing, ExtractionStatus.CONTOUR_REJECTED, None, float("nan")
    unseen = hidden_samples(samples.reshape(-1, 2), points, flags)
    contour = np.where(unseen[:, None], np.nan, samples.reshape(-1, 2)).ravel()
    return contour, ExtractionStatus.OK, memory, float(unseen.mean())


class TargetOutline(NamedTuple):
    """The object's outline where the target contour was recorded (N x 2, px, seen whole)
    and that contour's samples (K x 2, px), by the same camera."""

    outline: np.ndarray
    samples: np.ndarray


def _on_target(composite: tuple, runs: list[np.ndarray], target: TargetOutline,
               grasp_point: np.ndarray, num_samples: int, start_rule: str) -> tuple | None:
    """The whole outline with its hidden stretches filled from the target's outline
    instead of the last one seen whole: registered onto the seen runs from where the
    target's samples go to those of ``composite`` (the last whole outline's filling), so
    that what the seen runs leave open takes the target's shape. The nearer the target,
    the nearer the truth: at the target it is the target's own outline, its samples the
    target's. None where it does not fit (the composite's filling stays)."""
    try:
        samples = closed_contour_samples(composite[0], grasp_point, num_samples, start_rule)
    except ValueError:
        return None
    start = homography_between(target.samples, samples.reshape(-1, 2))
    homography = None if start is None else registered(target.outline, np.vstack(runs), start)
    if homography is None:
        return None
    return composite_outline(runs, _mapped((homography / homography[2, 2]).ravel()[:8],
                                           target.outline)[0])


def camera_depth(image: ImageDepth32F, rgb: np.ndarray) -> np.ndarray:
    """The depth image's pixels (H x W, m) when it is the colour image's camera's (its
    size); a one-line error otherwise."""
    depth = np.asarray(image.data)
    if depth.shape[:2] != rgb.shape[:2]:
        raise ValueError(f"the depth image is {depth.shape[1]} x {depth.shape[0]} px, the "
                         f"colour image {rgb.shape[1]} x {rgb.shape[0]}: one camera's "
                         "two images are needed")
    return depth.reshape(depth.shape[0], depth.shape[1])


class OccludedContourExtractor(_Extractor):
    """Closed-contour extraction that tells the object's samples from those an occluder
    hides, from the same camera's depth image (see the module).

    .. pydrake_system::

        name: OccludedContourExtractor
        input_ports:
        - color_image
        - grasp_point
        - depth_image
        output_ports:
        - contour
        - status
        - hidden_fraction
        - object_outline

    As ``ContourExtractor`` (``contour`` 2K, NaN unless the status is OK), with each
    hidden sample NaN; ``depth_image`` an ``ImageDepth32F`` (m), the color image's camera's;
    ``hidden_fraction`` the share of the K samples hidden; ``object_outline`` (abstract,
    N x 2 px) the object's outline when it is seen whole, else empty (0 x 2): what a
    target recording keeps (``set_target_outline``). The last outline seen whole and its
    homography onto the last frame's are abstract state, updated every ``period`` at the
    servo's instants (None: no tracking, each frame from scratch); so is the frame's
    result, extracted once. The target's outline is an abstract parameter (none by
    default: the hidden stretches are filled from the last whole outline alone).
    """

    def __init__(self, num_samples: int, hsv_low, hsv_high, depth_range,
                 period: float | None = 1.0 / 30.0, min_area: float = 200.0,
                 start_rule: str = "ray", edges: str = "pixel"):
        super().__init__(num_samples)
        self._low, self._high, self._min_area = hsv_low, hsv_high, min_area
        self._range = tuple(float(value) for value in depth_range)
        self._start_rule, self._edges = start_rule, checked_edges(edges)
        self._grasp_port = self.DeclareVectorInputPort("grasp_point", 2)
        self._depth_port = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F()))
        self._previous_state = self.DeclareAbstractState(AbstractValue.Make(_NoOutline()))
        self._target_parameter = self.DeclareAbstractParameter(AbstractValue.Make(_NoOutline()))
        frame_ticket = self._declare_frame_state()
        if period is not None:
            self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._track)
        self._declare_contour_outputs({self._grasp_port.ticket(), self._depth_port.ticket(),
                                       self.abstract_state_ticket(self._previous_state),
                                       self.abstract_parameter_ticket(
                                           AbstractParameterIndex(self._target_parameter)),
                                       frame_ticket})
        self._fraction_port = self.DeclareVectorOutputPort(
            "hidden_fraction", 1, lambda context, output: output.SetFromVector(
                [self._cache.Eval(context)[3]]), {self._cache.ticket()})
        self._outline_port = self.DeclareAbstractOutputPort(
            "object_outline", lambda: AbstractValue.Make(np.zeros((0, 2))),
            self._calc_object_outline, {self._cache.ticket()})

    def get_grasp_point_input_port(self):
        return self._grasp_port

    def get_depth_image_input_port(self):
        return self._depth_port

    def get_hidden_fraction_output_port(self):
        return self._fraction_port

    def get_object_outline_output_port(self):
        return self._outline_port

    def set_target_outline(self, context, outline, samples) -> None:
        """Fill hidden stretches from the target's ``outline`` (N x 2 px, as
        ``object_outline`` gave it at the target) whose contour's samples are
        ``samples`` (the 2K contour, or the 3K RGB-D one: its u, v first) in ``context``;
        one-line error on anything else."""
        outline = np.asarray(outline, dtype=float)
        samples = np.asarray(samples, dtype=float).ravel()
        if samples.size in (2 * self._K, 3 * self._K):
            samples = samples[:2 * self._K].reshape(self._K, 2)
        if samples.shape != (self._K, 2) or outline.ndim != 2 or outline.shape[1] != 2 or \
                len(outline) < 8 or not (np.all(np.isfinite(outline)) and
                                         np.all(np.isfinite(samples))):
            raise ValueError("a target outline is N >= 8 finite pixel points (N x 2) with "
                             "its contour's K finite samples")
        context.get_mutable_abstract_parameter(int(self._target_parameter)).set_value(
            TargetOutline(outline.copy(), samples.copy()))

    def _calc_object_outline(self, context, value):
        memory, hidden = self._cache.Eval(context)[2:]
        whole = memory is not None and hidden == 0.0
        value.set_value(np.array(memory[0], copy=True) if whole else np.zeros((0, 2)))

    def _calc_extraction(self, context, value):
        self._tracked_extraction(context, value, (
            np.full(2 * self._K, np.nan), ExtractionStatus.OBJECT_LOST, None, float("nan")),
            self._extract)

    def _extract(self, context, rgb: np.ndarray) -> tuple:
        depth = camera_depth(self._depth_port.Eval(context), rgb)
        previous = context.get_abstract_state(self._previous_state).get_value()
        target = context.get_abstract_parameter(int(self._target_parameter)).get_value()
        return extract_occluded_contour(
            rgb, depth, np.asarray(self._grasp_port.Eval(context)), self._K, self._low,
            self._high, self._range, None if isinstance(previous, _NoOutline) else previous,
            self._min_area, self._start_rule, self._edges,
            None if isinstance(target, _NoOutline) else target)

    def _track(self, context, state):
        extracted = self._cache.Eval(context)
        self._stamp(context, state, extracted)
        if extracted[2] is not None:
            state.get_mutable_abstract_state(int(self._previous_state)).set_value(
                tuple(np.array(part, copy=True) for part in extracted[2]))


class _NoOutline:
    """Marker value: no previous outline yet."""
