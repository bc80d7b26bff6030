"""Beyond the plane: the 6-DoF servo on ``plate_6dof`` over seeded spatial targets, with
the 2-D and the RGB-D contour, both step policies and both sensors; and what the window M
does when the motions have six DoF."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.common import Experiment, count_fmt, default_scenario, table

#: The targets: up to 5 cm per translation axis, 0.3 rad per rotation axis (issue 20).
MAX_TRANSLATION, MAX_ROTATION = 0.05, 0.3
#: The plate's lowest point must stay this far above the table at a target (m).
TABLE_CLEARANCE = 0.005
CONTOURS = ("2d", "rgbd")
POLICIES = ("constant", "adaptive")
SENSORS = ("projected", "rendered")
#: Iterations a run may take: the constant alpha needs many (capped), the rendered
#: camera costs more per iteration.
MAX_ITERATIONS = {"projected": 1500, "rendered": 600}
WINDOWS = (5, 6, 8, 12)


def spatial_offsets(scenario, count: int, seed: int = 2026) -> np.ndarray:
    """``count`` seeded target offsets (dx, dy, dz, droll, dpitch, dyaw), uniform within
    the bounds, keeping those inside the workspace whose plate stays above the table
    (drawn in order: the first ``count`` that do)."""
    from benchmarks.target_sweep import sweep_offsets
    from systems.gripper_pose import pose_to_transform

    space = scenario.servo.pose_space
    candidates = sweep_offsets(20 * count, seed, MAX_TRANSLATION, MAX_ROTATION, 6)
    kept = []
    for offset in candidates:
        pose = scenario.target_pose(offset)
        lowest = scenario.object.lowest_height(pose_to_transform(pose, 0.0, space))
        if scenario.workspace_contains(pose) and lowest >= TABLE_CLEARANCE:
            kept.append(offset)
        if len(kept) == count:
            return np.array(kept)
    raise ValueError(f"only {len(kept)} of {len(candidates)} spatial targets are reachable")


def spatial_cell(scenario, offsets) -> dict:
    """A sweep's figures (``target_sweep.summarize``), the stalls, and the successful
    runs' median absolute pose error per axis (mm, mrad) and p90 of the position error."""
    from benchmarks.target_sweep import run_sweep, summarize

    rows = run_sweep(scenario, offsets)
    good = [row for row in rows if row["converged"] and row["final_ase"] < 1.0]
    errors = np.abs(np.array([row["final_pose_error"] for row in good])).reshape(-1, 6)
    position = np.linalg.norm(errors[:, :3], axis=1)
    return {**summarize(rows), "rows": rows,
            "stalls": sum(row["status"] == "stalled" for row in rows),
            "statuses": {status: sum(row["status"] == status for row in rows)
                         for status in sorted({row["status"] for row in rows})},
            "median_error_per_axis": (np.median(errors, axis=0) * 1e3).tolist()
            if good else [float("nan")] * 6,
            "median_position_error_mm": float(np.median(position) * 1e3) if good
            else float("nan"),
            "p90_position_error_mm": float(np.percentile(position, 90) * 1e3) if good
            else float("nan"),
            "median_rotation_error_mrad": float(np.median(np.linalg.norm(
                errors[:, 3:], axis=1)) * 1e3) if good else float("nan")}


def spatial_targets(output: Path, quick: bool, progress: bool, targets: int = 20) -> dict:
    """plate_6dof over seeded spatial targets: {2-D, RGB-D contour} x {constant alpha,
    adaptive} x {projected, rendered}; then the window M (RGB-D, adaptive, projected)."""
    del output
    count = 1 if quick else targets
    base = default_scenario("plate_6dof")
    offsets = spatial_offsets(base, count)
    numbers = {"targets": count, "offsets": offsets.tolist(), "cells": {}, "windows": {}}
    cells = [(sensor, contour, policy) for sensor in SENSORS for contour in CONTOURS
             for policy in POLICIES]
    for sensor, contour, policy in tqdm(cells[:1] if quick else cells, desc="spatial_targets",
                                        disable=not progress):
        cap = 40 if quick else MAX_ITERATIONS[sensor]
        scenario = default_scenario("plate_6dof", f"servo.contour={contour}",
                                    f"servo.step_policy={policy}", f"max_iterations={cap}",
                                    sensor=sensor)
        numbers["cells"][f"{sensor}/{contour}/{policy}"] = {
            "sensor": sensor, "contour": contour, "policy": policy,
            "gain": scenario.servo.gain, "max_iterations": cap,
            **spatial_cell(scenario, offsets)}
    for window in tqdm(WINDOWS[:1] if quick else WINDOWS, desc="spatial windows",
                       disable=not progress):
        cap = 40 if quick else MAX_ITERATIONS["projected"]
        scenario = default_scenario(
            "plate_6dof", "servo.contour=rgbd", f"servo.window_size={window}",
            f"servo.num_features={min(6, window)}", f"max_iterations={cap}")
        numbers["windows"][str(window)] = {"window": window, **spatial_cell(scenario, offsets)}
    return numbers


def _success(cell: dict) -> str:
    failed = {status: n for status, n in cell["statuses"].items() if status != "converged"}
    parts = ", ".join(f"{n} {status}" for status, n in failed.items())
    return f"{cell['successes']}/{cell['runs']}" + (f" ({parts})" if parts else "")


def _errors(cell: dict) -> str:
    mm = "/".join(count_fmt(value, 1) for value in cell["median_error_per_axis"][:3])
    mrad = "/".join(count_fmt(value) for value in cell["median_error_per_axis"][3:])
    return f"{mm} mm, {mrad} mrad"


def spatial_verdict(numbers: dict) -> str:
    """The issue's goal judged on the numbers: projected, adaptive, RGB-D at least 18/20
    converged with median pose errors <= 5 mm and <= 30 mrad; rendered within a factor 2
    of those errors."""
    cells = numbers["cells"]
    goal, rendered = cells.get("projected/rgbd/adaptive"), cells.get("rendered/rgbd/adaptive")
    if goal is None:
        return "The goal's cell (projected, RGB-D, adaptive) was not measured."
    runs = numbers["targets"]
    met = goal["successes"] >= 0.9 * runs and goal["median_position_error_mm"] <= 5.0 and \
        goal["median_rotation_error_mrad"] <= 30.0
    text = (f"Goal (projected, adaptive, RGB-D: >= {0.9 * runs:.0f}/{runs} converged, median "
            f"errors <= 5 mm and <= 30 mrad): {'met' if met else 'NOT met'} "
            f"({goal['successes']}/{goal['runs']}, {count_fmt(goal['median_position_error_mm'], 1)}"
            f" mm, {count_fmt(goal['median_rotation_error_mrad'])} mrad).")
    if rendered is not None:
        ratios = [rendered[key] / max(goal[key], 1e-9) for key in (
            "median_position_error_mm", "median_rotation_error_mrad")]
        within = all(ratio <= 2.0 for ratio in ratios)
        text += (f" Rendered within a factor 2 of those errors: {'yes' if within else 'no'} "
                 f"({rendered['successes']}/{rendered['runs']}, "
                 f"{count_fmt(rendered['median_position_error_mm'], 1)} mm, "
                 f"{count_fmt(rendered['median_rotation_error_mrad'])} mrad).")
    return text


def render_spatial_targets(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["sensor"], cell["contour"], f"{cell['policy']} (alpha {cell['gain']:g})",
             _success(cell), count_fmt(cell["median_iterations"]),
             count_fmt(cell["p90_iterations"]), count_fmt(cell["median_position_error_mm"], 1),
             count_fmt(cell["median_rotation_error_mrad"]), _errors(cell), cell["stalls"]]
            for cell in numbers["cells"].values()]
    windows = [[cell["window"], _success(cell), count_fmt(cell["median_iterations"]),
                count_fmt(cell["p90_iterations"]), count_fmt(cell["median_position_error_mm"], 1),
                count_fmt(cell["median_rotation_error_mrad"])]
               for cell in numbers["windows"].values()]
    return [
        ("title", "## Spatial targets: the 6-DoF servo on `plate_6dof` (beyond the paper)"),
        ("setup", f"{numbers['targets']} seeded targets (up to 5 cm per translation axis, "
                  "0.3 rad per rotation axis; drawn in order, those outside the workspace or "
                  "putting the plate into the table skipped), the default profile, M = 8, "
                  "k = 6, the ASE threshold 0.1 px. Success: converged (final ASE < 0.1 px, "
                  "so < 1 px); iterations and pose errors of the successful runs (position: "
                  "the norm; rotation: the angle left; per axis: median |error| in x / y / z, "
                  "then about x / y / z). Runs capped at "
                  f"{MAX_ITERATIONS['projected']} (projected) and "
                  f"{MAX_ITERATIONS['rendered']} (rendered) iterations."),
        ("table", table(["sensor", "contour", "step policy", "success", "median its",
                         "p90 its", "median position error mm", "median rotation error mrad",
                         "median error per axis", "stalls"], rows)),
        ("verdict", spatial_verdict(numbers)),
        ("windows", table(["window M", "success", "median its", "p90 its",
                           "median position error mm", "median rotation error mrad"],
                          windows)),
    ]


EXPERIMENTS = (Experiment("spatial_targets", spatial_targets, render_spatial_targets),)
