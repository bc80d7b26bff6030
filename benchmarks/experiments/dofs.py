"""The paper's worry, measured: "with higher DOF, the algorithm will more likely get stuck
in local minima" (Sect. 7). On the plate, the cable in space and the sponge in space,
targets that differ from the start only in the plane (dx, dy, dyaw), servoed with the
three planar DoFs (``servo.dofs: [x, y, rz]``, the others held) and with all six (the
extra three free): how often each stalls or ends elsewhere, its iterations, final ASE and
true shape error (``dof_and_local_minima``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.common import (
    Experiment,
    count_fmt,
    default_scenario,
    success_text,
    table,
)
from benchmarks.experiments.spatial import MAX_TRANSLATION, SPATIAL_SCENES

#: The scenes and their in-plane target bounds (m per translation axis, rad in yaw).
SCENES = {"plate_6dof": (MAX_TRANSLATION, 0.3), **{scene: bounds for scene, (_, bounds)
                                                 in SPATIAL_SCENES.items()}}
#: The DoF sets compared: the plane's three, and all six.
DOF_SETS = {"m = 3 (x, y, rz)": "[x, y, rz]", "m = 6": "[x, y, z, rx, ry, rz]"}
CONTOURS = ("2d", "rgbd")
TARGETS = 10
MAX_ITERATIONS = 1500
PLANE_SEED = 2027


def plane_offsets(scenario, count: int, bounds, seed: int = PLANE_SEED) -> np.ndarray:
    """``count`` seeded offsets (dx, dy, 0, 0, 0, dyaw) uniform within ``bounds``, the
    first that keep the robot in its workspace."""
    rng = np.random.default_rng(seed)
    kept = []
    for _ in range(50 * count):
        dx, dy, dyaw = rng.uniform(-1.0, 1.0, 3) * [bounds[0], bounds[0], bounds[1]]
        offset = np.array([dx, dy, 0.0, 0.0, 0.0, dyaw])
        if scenario.workspace_contains(scenario.target_pose(offset)):
            kept.append(offset)
        if len(kept) == count:
            return np.array(kept)
    raise ValueError(f"only {len(kept)} in-plane targets of {scenario.name} are reachable")


def _cell(rows: list[dict]) -> dict:
    """A cell's summary over every run (a local minimum is where a run ends, converged or
    not): the sweep's figures, stalls, median final ASE and the shape errors' median and
    largest."""
    from benchmarks.target_sweep import status_counts, summarize

    shapes = [row["final_shape_error_mm"]["max"] for row in rows
              if row.get("final_shape_error_mm") is not None]
    ase = [row["final_ase"] for row in rows if np.isfinite(row["final_ase"])]
    return {**summarize(rows), "rows": rows, "statuses": status_counts(rows),
            "stalls": sum(row["status"] == "stalled" for row in rows),
            "median_final_ase": float(np.median(ase)) if ase else None,
            "median_end_shape_error_mm": float(np.median(shapes)) if shapes else None,
            "max_end_shape_error_mm": float(np.max(shapes)) if shapes else None}


def dof_and_local_minima(output: Path, quick: bool, progress: bool) -> dict:
    """Each scene of ``SCENES`` over ``TARGETS`` in-plane targets, projected, adaptive,
    2-D and RGB-D contour, with each DoF set of ``DOF_SETS``."""
    from benchmarks.target_sweep import run_sweep

    del output
    count = 1 if quick else TARGETS
    cells = [(scene, contour, label) for scene in SCENES for contour in CONTOURS
             for label in DOF_SETS]
    numbers = {"targets": count, "bounds": {scene: list(b) for scene, b in SCENES.items()},
               "cells": {}}
    for scene, contour, label in tqdm(cells[:2] if quick else cells,
                                      desc="dof_and_local_minima", disable=not progress):
        scenario = default_scenario(scene, f"servo.contour={contour}",
                                    f"servo.dofs={DOF_SETS[label]}",
                                    f"max_iterations={40 if quick else MAX_ITERATIONS}")
        offsets = plane_offsets(scenario, count, SCENES[scene])
        numbers["cells"][f"{scene}/{contour}/{label}"] = {
            "scene": scene, "contour": contour, "dofs": label,
            **_cell(run_sweep(scenario, offsets))}
    return numbers


def render_dof_and_local_minima(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["scene"], cell["contour"], cell["dofs"], success_text(cell),
             cell["stalls"], count_fmt(cell["median_iterations"]),
             "-" if cell["median_final_ase"] is None else f"{cell['median_final_ase']:.3g}",
             count_fmt(cell["median_end_shape_error_mm"], 1),
             count_fmt(cell["max_end_shape_error_mm"], 1)]
            for cell in numbers["cells"].values()]
    bounds = "; ".join(f"`{scene}` {1e3 * b[0]:g} mm, {b[1]:g} rad"
                       for scene, b in numbers["bounds"].items())
    return [
        ("title", "## DoF and local minima: the paper's worry, measured (beyond the paper)"),
        ("setup", f"{numbers['targets']} seeded targets per scene that differ from the start "
                  f"only in the plane (|dx| and |dy| up to, |dyaw| up to: {bounds}), the projected "
                  "sensor, the adaptive step, the default profile; the servo commands the "
                  "plane's three DoFs (`servo.dofs: [x, y, rz]`, the others held) or all six "
                  "(the extra three free to wander). Success as in the spatial targets; the "
                  "final ASE and the true shape error (mm: the largest distance of one of "
                  "the object's points from where it was at the target) over every run, "
                  "where it ended."),
        ("table", table(["scene", "contour", "DoFs", "success", "stalls", "median its",
                         "median final ASE px", "median shape error mm",
                         "largest shape error mm"], rows)),
    ]


EXPERIMENTS = (Experiment("dof_and_local_minima", dof_and_local_minima,
                          render_dof_and_local_minima),)
