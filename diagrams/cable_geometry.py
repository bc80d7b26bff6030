"""Pure geometry of a cable discretized into N equal rigid segments in the plane.

Segment i spans arc length [i h, (i+1) h], h = L / N, and its frame sits at its
start with +x along the segment. Joint 0 clamps segment 0 to the left tip (a
half-segment away from the first segment's middle), joint i joins segments i-1
and i. The joint angles are the turning angles between consecutive headings.
"""

import numpy as np


def segment_length(length: float, num_segments: int) -> float:
    return length / num_segments


def bending_spring_stiffnesses(bending_stiffness: float, length: float,
                               num_segments: int) -> np.ndarray:
    """Joint stiffnesses (N m / rad) discretizing EI: EI / h between segments (the
    curvature at an interior joint spreads over one segment length) and 2 EI / h at the
    clamp (over half a segment)."""
    h = segment_length(length, num_segments)
    k = np.full(num_segments, bending_stiffness / h)
    k[0] = 2.0 * bending_stiffness / h
    return k


def arc_joint_angles(curvature: float, length: float, num_segments: int) -> np.ndarray:
    """Joint angles of the discrete chain whose equilibrium under a pure end moment is the
    circular arc of the given curvature (each joint turns by kappa times its share of arc)."""
    h = segment_length(length, num_segments)
    angles = np.full(num_segments, curvature * h)
    angles[0] = 0.5 * curvature * h
    return angles


def segment_poses(left_tip, joint_angles: np.ndarray, length: float) -> np.ndarray:
    """(N + 1, 3) planar poses (x, y, heading): each segment's start, then the right tip
    (whose heading is the last segment's)."""
    x, y, heading = np.asarray(left_tip, dtype=float)
    h = segment_length(length, len(joint_angles))
    headings = heading + np.cumsum(joint_angles)
    steps = h * np.column_stack([np.cos(headings), np.sin(headings)])
    starts = np.vstack([[x, y], [x, y] + np.cumsum(steps, axis=0)])
    return np.column_stack([starts, np.concatenate([headings, headings[-1:]])])


def arc_end_pose(left_tip, curvature: float, length: float, num_segments: int) -> np.ndarray:
    """Right-tip pose (x, y, heading) of the initial arc: where the gripper starts."""
    angles = arc_joint_angles(curvature, length, num_segments)
    return segment_poses(left_tip, angles, length)[-1]
