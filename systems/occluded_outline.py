"""Which part of a camera's outline is the object's and which an occluder's (issue 27).

Where something in front of the object (a bar, the robot's tool) covers part of it, the
segmented blob's boundary runs along the occluder's edge: points of no edge of the
object. With a depth image they show themselves: just outside the boundary the depth is
nearer than just inside it (``hidden_outline_points``, a depth discontinuity toward the
camera; the image border hides too). The contour is then sampled, as always, by arc
length along the whole outline, but the object's outline there is unknown: each hidden
stretch is replaced by the previous frame's outline between the same ends, moved onto
this frame's seen outline by a homography (iterated closest points: exact for a plane's
outline between two poses, ``registered``; ``composite_outline``), and the samples that
fall on a replaced stretch are hidden (NaN: ``systems.occlusion`` fills them from the
servo's window). The arc length and the ordering's start come out as the whole outline's,
up to the object's change since the previous frame along the hidden stretch; with no
previous frame the hidden stretch is the occluder's edge itself (its samples hidden,
the others shifted by the difference in length: the first frame only).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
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
#: The price of changing the outline's shape, against the seen points' distances (per
#: point): small, so that whatever they see they decide.
REGISTRATION_DAMPING = 1e-2


def hidden_outline_points(outline: np.ndarray, depth_image: np.ndarray, near: float,
                          far: float, reach: float = HIDE_REACH,
                          margin: float = HIDE_MARGIN, grow: int = HIDE_GROW) -> np.ndarray:
    """Which points of a closed outline (N x 2, px, about 1 px apart) are an occluder's
    edge or the image border's: the depth ``reach`` px outside more than ``margin`` nearer
    than the object's own depths ``reach`` and 2 ``reach`` px inside, continued out to it
    (a line), say; or, where those are not valid, than the one ``reach`` inside."""
    outline = np.asarray(outline, dtype=float)
    image = np.asarray(depth_image, dtype=float).reshape(depth_image.shape[0],
                                                          depth_image.shape[1])
    normals = outward_normals(outline, True, half_window=2)
    outside = bilinear_depths(image, outline + reach * normals, near, far)
    inside = bilinear_depths(image, outline - reach * normals, near, far)
    deeper = bilinear_depths(image, outline - 2 * reach * normals, near, far)
    # The object's surface continued outwards (a steep face changes depth fast across
    # the image), what the depth outside must be nearer than.
    expected = np.where(np.isfinite(deeper), 3 * inside - 2 * deeper, inside)
    with np.errstate(invalid="ignore"):
        hidden = np.isfinite(outside) & ~(expected - outside <= margin)
    height, width = image.shape
    hidden |= (outline[:, 0] < BORDER_PX) | (outline[:, 1] < BORDER_PX) | \
        (outline[:, 0] > width - 1 - BORDER_PX) | (outline[:, 1] > height - 1 - BORDER_PX)
    if grow and hidden.any() and not hidden.all():
        grown = hidden.copy()
        for shift in range(1, grow + 1):
            grown |= np.roll(hidden, shift) | np.roll(hidden, -shift)
        hidden = grown
    return hidden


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


def registered(reference: np.ndarray, seen: np.ndarray, homography: np.ndarray,
               iterations: int = REGISTRATION_ITERATIONS) -> np.ndarray | None:
    """The homography (3 x 3) that moves ``reference`` (the last outline seen whole,
    N x 2) onto this frame's ``seen`` points (M x 2) best, from ``homography`` (the last
    frame's): Gauss-Newton on each seen point's distance to the moved outline along its
    normal there (point to line: a stretch slides along itself freely, so its ends and
    corners decide, at once), damped by the change of the outline's shape (what no seen
    point constrains keeps its shape). A plane's outline moves exactly so between two poses, others
    nearly. None when none fits (too few points, degenerate)."""
    if len(seen) < 8 or abs(homography[2, 2]) < 1e-12:
        return None
    parameters = (homography / homography[2, 2]).ravel()[:8]
    size = float(np.mean(np.abs(reference)))
    shape = np.array([size, size, 0.0, size, size, 0.0, size**2, size**2])
    for _ in range(iterations):
        moved, jacobian = _mapped(parameters, reference)
        if not np.all(np.isfinite(moved)):
            return None
        nearest = cKDTree(moved).query(seen)[1]
        normals = outward_normals(moved, True, half_window=2)[nearest]
        residual = np.sum(normals * (moved[nearest] - seen), axis=1)
        rows = np.einsum("nk,nkp->np", normals, jacobian[nearest])
        # What the seen points cannot tell (the hidden end's place along its own sides)
        # stays as it was: a step pays for changing the outline's shape (its scale, shear
        # and perspective, in px over the outline), not for moving it.
        normal = rows.T @ rows + REGISTRATION_DAMPING * len(seen) * np.diag(shape**2)
        step = np.linalg.solve(normal, -rows.T @ residual)
        parameters = parameters + step
        if np.max(np.abs(step[[2, 5]])) < 1e-6:
            break
    return _homography(parameters)


def composite_outline(runs: list[np.ndarray], moved: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray] | None:
    """The object's whole outline: the seen ``runs`` (of any of its blobs) in the order
    the last whole outline, ``moved`` onto them (``registered``), passes them, each gap
    between two filled with that outline's stretch between them; and which points are
    unseen. None when the runs do not follow it in order (more of them than it has room
    for, or one backwards)."""
    n = len(moved)
    placed = sorted(((int(np.argmin(np.linalg.norm(moved - run[0], axis=1))),
                      int(np.argmin(np.linalg.norm(moved - run[-1], axis=1))), run)
                     for run in runs), key=lambda item: item[0])
    spans = [(end - begin) % n for begin, end, _ in placed]
    if sum(spans) >= n:
        return None
    points, flags = [], []
    for k, (begin, end, run) in enumerate(placed):
        following = placed[(k + 1) % len(placed)][0]
        if len(placed) > 1 and spans[k] >= (following - begin) % n:
            return None  # this run's stretch overlaps the next one's
        points.append(run)
        flags.append(np.zeros(len(run), bool))
        gap = (following - end) % n
        if gap >= 2:
            points.append(moved[(end + np.arange(1, gap)) % n])
            flags.append(np.ones(gap - 1, bool))
    return np.vstack(points), np.concatenate(flags)


def hidden_samples(samples: np.ndarray, points: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """Which samples (K x 2) lie on a stretch of the outline ``points`` that ``flags``
    marks unseen: the flag of the nearest outline point."""
    distances = np.linalg.norm(samples[:, None, :] - points[None, :, :], axis=2)
    return flags[np.argmin(distances, axis=1)]


def extract_occluded_contour(rgb: np.ndarray, depth_image: np.ndarray,
                             grasp_point: np.ndarray, num_samples: int, hsv_low, hsv_high,
                             depth_range, previous: tuple | None = None,
                             min_area: float = 200.0, start_rule: str = "ray",
                             edges: str = "pixel"):
    """The closed contour c (2K, its hidden samples NaN), a status, the memory of the
    object's outline (the next frame's ``previous``: the last outline seen whole and the
    homography that moves it onto this frame's; None: none, the memory kept as it was)
    and the share of samples hidden: ``extract_closed_contour``'s pipeline on every blob
    of the object's colour, allowed to touch the border, with the hidden stretches found
    and replaced (see the module)."""
    nothing = np.full(2 * num_samples, np.nan)
    outlines = blob_outlines(segment_hsv(rgb, hsv_low, hsv_high), min_area)
    if not outlines or not np.all(np.isfinite(grasp_point)):
        return nothing, ExtractionStatus.OBJECT_LOST, None, float("nan")
    if edges == "subpixel":
        outlines = [refine_boundary(rgb, outline) for outline in outlines]
    hidden = [hidden_outline_points(outline, depth_image, *depth_range)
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

    As ``ContourExtractor`` (``contour`` 2K, NaN unless the status is OK), with each
    hidden sample NaN; ``depth_image`` an ``ImageDepth32F`` (m), the color image's camera's;
    ``hidden_fraction`` the share of the K samples hidden. The last outline seen whole
    and its homography onto the last frame's are abstract state, updated every
    ``period`` at the servo's instants (None: no tracking, each frame from scratch); so is
    the frame's result, extracted once.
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
        frame_ticket = self._declare_frame_state()
        if period is not None:
            self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._track)
        self._declare_contour_outputs({self._grasp_port.ticket(), self._depth_port.ticket(),
                                       self.abstract_state_ticket(self._previous_state),
                                       frame_ticket})
        self._fraction_port = self.DeclareVectorOutputPort(
            "hidden_fraction", 1, lambda context, output: output.SetFromVector(
                [self._cache.Eval(context)[3]]), {self._cache.ticket()})

    def get_grasp_point_input_port(self):
        return self._grasp_port

    def get_depth_image_input_port(self):
        return self._depth_port

    def get_hidden_fraction_output_port(self):
        return self._fraction_port

    def _calc_extraction(self, context, value):
        self._tracked_extraction(context, value, (
            np.full(2 * self._K, np.nan), ExtractionStatus.OBJECT_LOST, None, float("nan")),
            self._extract)

    def _extract(self, context, rgb: np.ndarray) -> tuple:
        depth = np.asarray(self._depth_port.Eval(context).data)
        if depth.shape[:2] != rgb.shape[:2]:
            raise ValueError(f"the depth image is {depth.shape[1]} x {depth.shape[0]} px, the "
                             f"colour image {rgb.shape[1]} x {rgb.shape[0]}: one camera's "
                             "two images are needed")
        previous = context.get_abstract_state(self._previous_state).get_value()
        return extract_occluded_contour(
            rgb, depth, np.asarray(self._grasp_port.Eval(context)), self._K, self._low,
            self._high, self._range, None if isinstance(previous, _NoOutline) else previous,
            self._min_area, self._start_rule, self._edges)

    def _track(self, context, state):
        extracted = self._cache.Eval(context)
        self._stamp(context, state, extracted)
        if extracted[2] is not None:
            state.get_mutable_abstract_state(int(self._previous_state)).set_value(
                tuple(np.array(part, copy=True) for part in extracted[2]))


class _NoOutline:
    """Marker value: no previous outline yet."""
