"""Where the servo may command the robot: a box of poses and a disc of reachable grasp
points (a safety net, not in the paper: commands are clamped into it and the status says
WORKSPACE_LIMITED)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class PlanarWorkspace(NamedTuple):
    """Where the servo may command the robot: a box of planar poses (x, y, theta) and a
    disc of reachable grasp points (x, y) (a cable's held tip within its reach of the
    clamped one; unbounded by default)."""

    lower: np.ndarray
    upper: np.ndarray
    reach_center: np.ndarray = np.zeros(2)
    reach_radius: float = np.inf

    @staticmethod
    def of(workspace) -> PlanarWorkspace:
        """From None (unbounded), (lower, upper), (lower, upper, center, radius) or a
        PlanarWorkspace; a ValueError when it is malformed or empty."""
        if workspace is None:
            return PlanarWorkspace(np.full(3, -np.inf), np.full(3, np.inf))
        lower, upper, *reach = workspace
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        if lower.shape != (3,) or upper.shape != (3,) or np.any(lower >= upper):
            raise ValueError("workspace must be (lower, upper), 3 values each, lower < upper")
        center, radius = (np.zeros(2), np.inf) if not reach else (
            np.asarray(reach[0], dtype=float), float(reach[1]))
        if center.shape != (2,) or not np.all(np.isfinite(center)) or not radius > 0:
            raise ValueError("workspace reach needs a finite centre (x, y) and a radius > 0")
        return PlanarWorkspace(lower, upper, center, radius)

    def contains(self, pose: np.ndarray) -> bool:
        return bool(np.all(pose >= self.lower) and np.all(pose <= self.upper) and
                    np.hypot(*(pose[:2] - self.reach_center)) <= self.reach_radius * (1 + 1e-12))

    def clamp(self, command: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """``command`` moved into the workspace: into the box, onto the reach disc towards
        its centre, into the box again; ``fallback`` (a pose inside: the current one) in
        the rare corner where that still leaves the disc."""
        command = np.clip(command, self.lower, self.upper)
        offset = command[:2] - self.reach_center
        distance = float(np.hypot(*offset))
        if distance <= self.reach_radius:
            return command
        command[:2] = self.reach_center + offset * (self.reach_radius / distance)
        command = np.clip(command, self.lower, self.upper)
        return command if self.contains(command) else fallback.copy()
