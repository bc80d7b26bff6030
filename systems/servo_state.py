"""The servo controller's phases and its whole evolving state, one record.

``ServoStatus`` is what the controller's ``status`` port says; ``ServoState`` is everything
it carries from one frame to the next, stored in its Context as one discrete-state vector
(``systems._framework.RecordLayout``): cloning, resetting and comparing a run's contexts
covers termination, stall, settling and recovery bookkeeping too.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class ServoStatus(enum.IntEnum):
    """Phase of the servo, as output on the ``status`` port (a float code)."""

    INITIALISING = 0
    SERVOING = 1
    CONVERGED = 2
    #: servoing, but the last motion was scaled down to the per-iteration motion limit
    MOTION_LIMITED = 3
    #: servoing, but the command was clamped into the robot's workspace box
    WORKSPACE_LIMITED = 4
    #: no usable contour this frame (object lost, contour rejected): holding the pose
    HOLDING = 5
    #: the best ASE has not improved by ``stall_tolerance`` for ``stall_iterations``
    #: iterations (and every recovery is spent): holding the pose (the run ends)
    STALLED = 6
    #: no usable contour for ``lost_frames`` frames in a row: holding (the run ends)
    LOST = 7
    #: the stall detector fired: a fresh burst of M random motions rebuilds the window
    RECOVERING = 8
    #: the termination rule was met on a frame at or above the ASE threshold (the paper's
    #: rule can be, e.g. on a garbage frame): the run ends, not converged
    TERMINATED_ABOVE_THRESHOLD = 9
    #: the termination rule was met with the robot away from its command: holding the pose
    #: the robot was at when the contour met it until the robot is there, then confirming
    SETTLING = 10
    #: too little of the contour is visible this frame (``servo.min_visible_fraction``,
    #: ``systems.occlusion``): holding the pose (LOST after ``lost_frames`` in a row)
    OCCLUDED = 11


#: Statuses of a servo whose termination rule was met (the run ends after it).
TERMINATED = (ServoStatus.CONVERGED, ServoStatus.TERMINATED_ABOVE_THRESHOLD)

#: The image motion (px per contour point) below which a planned step is no motion.
REST_PX = 1e-6
#: Statuses of a servo that moved by its control law.
MOVING = (ServoStatus.SERVOING, ServoStatus.MOTION_LIMITED, ServoStatus.WORKSPACE_LIMITED)
#: A lag not known (no measured pose connected): (translation, rotation).
NO_LAG = (np.nan, np.nan)


@dataclass(frozen=True)
class ServoState:
    """Everything the controller carries from one frame to the next (its Context)."""

    pose: np.ndarray  # r_i, the last command (m)
    local_target: np.ndarray  # s*_i (k; zeros when the step had none)
    history: np.ndarray  # the robust rule's last h iterations' ASE (NaN until filled)
    # ... and their largest sample errors (px): the bound is on their median too
    max_history: np.ndarray
    motion: np.ndarray  # the last decided delta_r (m)
    iteration: int = 0  # decisions taken on a usable contour
    frame: int = 0  # decision instants (frames), with or without a contour
    status: ServoStatus = ServoStatus.INITIALISING  # the phase (LOST ends the run)
    holding: bool = False  # the last frame had no usable contour
    occluded: bool = False  # ... because too little of it was visible (OCCLUDED)
    ase: float = np.nan  # ASE of the last iteration
    max_sample_error: float = np.nan  # its largest sample distance from the target's (px)
    depth_error: float = np.nan  # its RMS depth difference (m; RGB-D contours, else NaN)
    # How far the robot was from its command at the last decision (m, rad; NaN: unknown).
    lag: np.ndarray = NO_LAG
    settle_start: int = -1  # the frame SETTLING began (-1: not settling)
    settles: int = 0  # times the rule was met while the robot lagged
    best_ase: float = np.inf  # the stall detector's best ASE, and its iteration
    best_iteration: int = 0
    termination_frame: int = -1  # the frame the termination was first met (-1: not yet)
    recoveries: int = 0  # recoveries started
    recovery_start: int = -1  # the iteration the last one started (-1: none)
    holding_run: int = 0  # frames in a row without a usable contour
    gain: float = 0.0  # alpha_i of the step policy
    promised: float = 0.0  # the ASE decrease the last step promised (adaptive policy)
    # How far (px, RMS per contour point) the last step should move the contour in the
    # image: the law's planned feature change (inf for a random motion, 0 for a hold).
    # A frame that then repeats the previous one bit for bit is a scene at rest only if
    # this is below the camera's resolution; else the camera did not respond.
    planned_px: float = 0.0
