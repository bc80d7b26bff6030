"""The paper's worry, measured: "with higher DOF, the algorithm will more likely get stuck
in local minima" (Sect. 7). On the plate, the cable in space and the sponge in space,
targets that differ from the start only in the plane (dx, dy, dyaw), servoed with the
three planar DoFs (``servo.dofs: [x, y, rz]``, the others held) and with all six (the
extra three free): how often each stalls or ends elsewhere, its iterations, final ASE and
true shape error (``dof_and_local_minima``). Which DoFs the cable in space should command,
its torsion stiff (the default) or free: all six, or five without the roll about the held
tip's tangent (world x there), the one direction a torsion-free cable hides from the
camera (``cable_dofs``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.common import (
    Experiment,
    count_fmt,
    default_scenario,
    paired_verdict,
    success_text,
    table,
)
from benchmarks.experiments.spatial import (
    MAX_TRANSLATION,
    SPATIAL_SCENES,
    spatial_cell,
    spatial_offsets,
)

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


#: cable_dofs: the cable's torsion (label -> its object.torsional_stiffness setting, None
#: for the scenario's) and the DoF sets (the held tip's tangent is world x at the start).
TORSIONS = {"stiff (GJ = EI / 1.3)": None, "free (GJ = 0)": "object.torsional_stiffness=0"}
CABLE_DOF_SETS = {"all six": "[x, y, z, rx, ry, rz]", "five, no roll": "[x, y, z, ry, rz]"}
CABLE_TARGETS = 10


def cable_dofs(output: Path, quick: bool, progress: bool) -> dict:
    """cable_3d over the first ``CABLE_TARGETS`` of spatial_targets' targets (which turn
    the tip about every axis), projected, adaptive, the RGB-D contour, each torsion of
    ``TORSIONS`` with each DoF set of ``CABLE_DOF_SETS``: success, iterations, the true
    shape error, and the gripper's roll error (how far the unseen direction drifts)."""
    del output
    count = 1 if quick else CABLE_TARGETS
    _, bounds = SPATIAL_SCENES["cable_3d"]
    offsets = spatial_offsets(default_scenario("cable_3d"), count, bounds=bounds)
    numbers = {"targets": count, "cells": {}}
    cells = [(torsion, dofs) for torsion in TORSIONS for dofs in CABLE_DOF_SETS]
    for torsion, dofs in tqdm(cells[:1] if quick else cells, desc="cable_dofs",
                              disable=not progress):
        settings = [setting for setting in (TORSIONS[torsion],) if setting is not None]
        scenario = default_scenario("cable_3d", *settings, "servo.contour=rgbd",
                                    f"servo.dofs={CABLE_DOF_SETS[dofs]}",
                                    f"max_iterations={40 if quick else MAX_ITERATIONS}")
        cell = spatial_cell(scenario, offsets)
        roll = [abs(row["final_pose_error"][3]) for row in cell["rows"]
                if row["final_pose_error"] is not None]
        numbers["cells"][f"{torsion}/{dofs}"] = {
            "torsion": torsion, "dofs": dofs, **cell,
            "errors": sum(row["status"] == "error" for row in cell["rows"]),
            "median_roll_error_mrad": 1e3 * float(np.median(roll)) if roll else None,
            "max_roll_error_mrad": 1e3 * float(np.max(roll)) if roll else None}
    return numbers


def cable_dofs_verdicts(numbers: dict) -> dict:
    """Per torsion, five DoFs against six: ``paired_verdict`` of their true shape errors
    over the targets both converged on (five ``lower``, ``higher`` or a ``tie`` within
    10 %), and the DoF set that picks: five when lower, all six otherwise (every spatial
    scene's default, kept unless a smaller set is measured better)."""
    cells = numbers["cells"]
    verdicts = {}
    for torsion in dict.fromkeys(cell["torsion"] for cell in cells.values()):
        six, five = (cells.get(f"{torsion}/{dofs}") for dofs in CABLE_DOF_SETS)
        if six is None or five is None:
            continue
        pairs = np.array([(fewer["final_shape_error_mm"]["max"],
                           every["final_shape_error_mm"]["max"])
                          for every, fewer in zip(six["rows"], five["rows"], strict=True)
                          if every["converged"] and fewer["converged"]]).reshape(-1, 2)
        if not len(pairs):
            continue
        verdict = paired_verdict(pairs[:, 0], pairs[:, 1])  # five's against six's
        verdicts[torsion] = {**verdict, "pick": "five, no roll" if verdict["verdict"] == "lower"
                             else "all six"}
    return verdicts


def render_cable_dofs(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["torsion"], cell["dofs"], success_text(cell),
             count_fmt(cell["median_iterations"]), count_fmt(cell["median_shape_error_mm"], 1),
             count_fmt(cell["max_shape_error_mm"], 1),
             count_fmt(cell["median_roll_error_mrad"]), count_fmt(cell["max_roll_error_mrad"]),
             cell["errors"]]
            for cell in numbers["cells"].values()]
    verdicts = cable_dofs_verdicts(numbers)
    return [
        ("title", "## The cable in space: which DoFs to command (beyond the paper)"),
        ("setup", f"`cable_3d` over the first {numbers['targets']} targets of the spatial "
                  "targets (each turns the held tip about every axis), the projected sensor, "
                  "the adaptive step, the RGB-D contour; the cable's torsion stiff (the "
                  "scenario's) or free, the servo commanding all six DoFs or five without "
                  "the roll about the held tip's tangent (world x there: the direction a "
                  "torsion-free cable hides from the camera). Success as in the spatial "
                  "targets; the true shape error of the successes; the gripper's roll error "
                  "|rx| over every run (how far the direction drifts, or is left); errors: "
                  "runs whose simulation or estimate failed."),
        ("table", table(["torsion", "DoFs", "success", "median its", "median shape error mm",
                         "largest shape error mm", "median roll error mrad",
                         "largest roll error mrad", "errors"], rows)),
        ("verdict", "Five DoFs against all six, by the true shape error over the targets "
                    "both converged on, paired by target, a 10 % margin (five are picked only "
                    "when lower: all six is every spatial scene's default): " + "; ".join(
                        f"torsion {torsion}: five {verdict['verdict']} (mean relative "
                        f"difference {verdict['mean']:+.2f}, standard error "
                        f"{verdict['standard_error']:.2f}, {verdict['seeds']} targets"
                        f"{'' if verdict['decided'] else ', undecided'}): {verdict['pick']}"
                        for torsion, verdict in verdicts.items()) + "."),
    ]


EXPERIMENTS = (Experiment("dof_and_local_minima", dof_and_local_minima,
                          render_dof_and_local_minima),
               Experiment("cable_dofs", cable_dofs, render_cable_dofs))
