"""A termination that reads the depths too (issue 27 item 4): the ASE rule met with the
object millimetres nearer or further than at the target is not convergence.
``servo.max_depth_error_mm`` bounds the RMS depth difference of the RGB-D contour from the
target's for either rule to be met; how often a bound turns a wrong end into a run that
servos on (or stalls), and what it costs, on plate_6dof over spatial_targets' targets
(``depth_bounds``): the projected sensor (exact depths) and the rendered camera (its depth
image read in a 5 x 5 window), unoccluded, and the rendered camera behind
``occlusions``' bar. And the ASE threshold against the sensing's floor
(``ase_thresholds``): a threshold the camera's contour resolves lets the servo on past
the ends the depths could not tell apart."""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from benchmarks.experiments.cameras import SENSINGS
from benchmarks.experiments.common import Experiment, count_fmt, default_scenario, table
from benchmarks.experiments.occlusions import (
    SCENE,
    WRONG_MM,
    WRONG_MRAD,
    _cell,
    _occluded_rows,
    _targets_seen,
    error_columns,
    outcome_columns,
)
from benchmarks.experiments.spatial import spatial_offsets

TARGETS = 20
#: The rendered camera's sensing of camera_errors beside its pixels: supersampled, sub-pixel
#: edges, inward depths (its cells without a bound are occlusions').
SHARP = "2x2, sub-pixel, inward"
#: (sensor, its sensing: None for the projected sensor, share of the target hidden,
#: bounds in mm: None is none, the default).
CELLS = (("projected", None, 0.0, (None, 1.0)),
         ("rendered", "pixel", 0.0, (None, 2.0, 3.0, 5.0)),
         ("rendered", "pixel", 0.3, (None, 3.0)),
         ("rendered", SHARP, 0.0, (3.0,)),
         ("rendered", SHARP, 0.3, (3.0,)))
MAX_ITERATIONS = {"projected": 1500, "rendered": 600}
#: ase_thresholds' cells: (sensor, sensing, share hidden, ASE thresholds px). 0.1 is the
#: scene's (for the projected sensor, from the contour's sensitivity: a millimetre moves
#: it a few hundredths of a px); 0.03 is 3 x the sharp sensing's floor (camera_errors: the
#: contour's change between nearby poses, p90 0.011 px on plate_6dof), 0.05 and 0.02
#: beside it.
THRESHOLD_CELLS = (("projected", None, 0.0, (0.03,)),
                   ("projected", None, 0.3, (0.03,)),
                   ("rendered", SHARP, 0.0, (0.1, 0.05, 0.03, 0.02)),
                   ("rendered", SHARP, 0.3, (0.1, 0.03)))


def depth_bounds(output: Path, quick: bool, progress: bool) -> dict:
    """Each cell of ``CELLS`` over ``TARGETS`` targets: RGB-D, adaptive, completed
    occlusions (``occlusions``' bar where a share is hidden), each bound."""
    del output
    runs = [(sensor, sensing, fraction, {"bound_mm": bound})
            for sensor, sensing, fraction, bounds in CELLS for bound in bounds]
    return _termination_cells(runs, quick, progress, "depth_bounds")


def ase_thresholds(output: Path, quick: bool, progress: bool) -> dict:
    """Each cell of ``THRESHOLD_CELLS`` over ``TARGETS`` targets, as ``depth_bounds``'
    (no depth bound), each ASE threshold."""
    del output
    runs = [(sensor, sensing, fraction, {"threshold_px": threshold})
            for sensor, sensing, fraction, thresholds in THRESHOLD_CELLS
            for threshold in thresholds]
    return _termination_cells(runs, quick, progress, "ase_thresholds")


def _termination_cells(runs: list, quick: bool, progress: bool, desc: str) -> dict:
    """plate_6dof's RGB-D servo over ``TARGETS`` targets in each of ``runs``: (sensor,
    sensing, share hidden, its settings: ``SETTINGS``' names -> values, None: the
    default)."""
    count = 1 if quick else TARGETS
    offsets = spatial_offsets(default_scenario(SCENE), count)
    seen = _targets_seen(SCENE, offsets)
    numbers = {"targets": count, "cells": {}}
    for sensor, sensing, fraction, setting in tqdm(runs[:1] if quick else runs, desc=desc,
                                                   disable=not progress):
        settings = ["servo.contour=rgbd", "servo.occlusion=complete",
                    f"max_iterations={40 if quick else MAX_ITERATIONS[sensor]}"]
        if sensor == "rendered":
            settings += ["sensor.occlusions=depth", *(part for parts in SENSINGS[sensing]
                                                      for part in parts)]
        settings += [f"servo.{SETTINGS[name]}={value}" for name, value in setting.items()
                     if value is not None]
        scenario = default_scenario(SCENE, *settings, sensor=sensor)
        rows, hidden = _occluded_rows(scenario, offsets, seen, fraction)
        key = "/".join([sensor, f"{fraction:g}", *map(str, setting.values())])
        numbers["cells"][key if sensing in (None, "pixel") else f"{key}/{sensing}"] = {
            "sensor": sensor, "sensing": sensing, "fraction": fraction, **setting,
            **_cell(rows, hidden)}
    return numbers


#: The settings a cell of ``_termination_cells`` may carry: its name -> the servo's field.
SETTINGS = {"bound_mm": "max_depth_error_mm", "threshold_px": "ase_threshold",
            "max_lead": "max_lead"}


def render_depth_bounds(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["sensor"],
             cell.get("sensing") or ("pixel" if cell["sensor"] == "rendered" else "-"),
             f"{cell['fraction']:.0%}",
             "none" if cell["bound_mm"] is None else f"{cell['bound_mm']:g}",
             *outcome_columns(cell), *error_columns(cell),
             count_fmt(cell["median_depth_error_mm"], 2), cell["wrong_verdicts"]]
            for cell in numbers["cells"].values()]
    return [
        ("title", "## A termination that reads the depths (issue 27)"),
        ("setup", f"`{SCENE}`, the RGB-D contour, {numbers['targets']} of spatial_targets' "
                  "targets, the adaptive step, `servo.occlusion: complete` (with the "
                  "rendered camera `sensor.occlusions: depth`, with its pixels or "
                  f"`{SHARP}` as in `occlusions`; hidden: `occlusions`' bar "
                  "at that share of the target); `servo.max_depth_error_mm`: the RMS depth "
                  "difference from the target's the termination also needs (none: the "
                  "default, the paper's). Pose errors and the depth error of the converged "
                  f"runs; a wrong verdict is a run converged more than {WRONG_MM:g} mm or "
                  f"{WRONG_MRAD:g} mrad from the target pose."),
        ("table", table(["sensor", "sensing", "hidden at target", "depth bound mm", "success",
                         "statuses", "median its", "median mm", "median mrad", "max mm",
                         "max mrad", "median depth error mm", "wrong verdicts"], rows)),
    ]


#: Issue 27's goals for the rendered camera on plate_6dof: share hidden -> (converged of
#: 20, median mm, median mrad; None: no bound), and no wrong verdict behind the bar.
GOALS = {0.0: (19, 1.0, 10.0), 0.3: (16, None, None)}


def threshold_goals(cell: dict) -> str:
    """Whether a rendered cell meets issue 27's goal for its share hidden."""
    least, mm, mrad = GOALS[cell["fraction"]]
    met = cell["successes"] >= least * cell["runs"] / TARGETS and (
        mm is None or cell["median_position_mm"] <= mm and
        cell["median_rotation_mrad"] <= mrad) and (mm is not None or not cell["wrong_verdicts"])
    return "met" if met else "not met"


def _goal_row(cell: dict, settings: tuple[str, ...], depth: bool) -> list:
    """A cell's row in the goal tables: sensor, sensing, share hidden, its ``settings``,
    outcomes, pose and shape errors, (``depth``: the depth error,) wrong verdicts, goal."""
    return [cell["sensor"], cell.get("sensing") or "-", f"{cell['fraction']:.0%}",
            *(f"{cell[name]:g}" for name in settings), *outcome_columns(cell),
            *error_columns(cell), count_fmt(cell["median_shape_error_mm"], 2),
            count_fmt(cell["max_shape_error_mm"], 2),
            *([count_fmt(cell["median_depth_error_mm"], 2)] if depth else []),
            cell["wrong_verdicts"],
            threshold_goals(cell) if cell["sensor"] == "rendered" else "-"]


def render_ase_thresholds(numbers: dict) -> list[tuple[str, str]]:
    rows = [_goal_row(cell, ("threshold_px",), depth=True)
            for cell in numbers["cells"].values()]
    return [
        ("title", "## The ASE threshold and the sensing's floor (issue 27)"),
        ("setup", f"`{SCENE}`, the RGB-D contour, {numbers['targets']} of spatial_targets' "
                  "targets, as `depth_bounds` (no depth bound), each `servo.ase_threshold` "
                  "(the scene's: 0.1 px). Pose, shape (the largest distance of a plate "
                  "point from where it was at the target) and depth errors of the "
                  f"converged runs; wrong verdicts as there; the goal: issue 27's for the "
                  "rendered camera (no bar: >= 19/20 converged, median <= 1 mm and <= 10 "
                  "mrad; 30 % hidden: >= 16/20 and no wrong verdict)."),
        ("table", table(["sensor", "sensing", "hidden at target", "ASE threshold px",
                         "success", "statuses", "median its", "median mm", "median mrad",
                         "max mm", "max mrad", "median shape mm", "max shape mm",
                         "median depth error mm", "wrong verdicts", "goal"], rows)),
    ]


#: anti_windup's cells: (sensor, sensing, share hidden, ASE threshold px, max_lead values
#: x the init amplitudes). 0.3 is 3 x the settling's lag bound (0.1 x the amplitudes), 1
#: the per-iteration motion limit; the rendered cells at ase_thresholds' 0.03 px (their
#: row without a bound is there), the projected at the scene's threshold.
LEAD_CELLS = (("projected", None, 0.0, 0.1, (0.3,)),
              ("projected", None, 0.3, 0.1, (0.3,)),
              ("rendered", SHARP, 0.0, 0.03, (0.3, 1.0)),
              ("rendered", SHARP, 0.3, 0.03, (0.3, 1.0)))


def anti_windup(output: Path, quick: bool, progress: bool) -> dict:
    """Each cell of ``LEAD_CELLS`` over ``TARGETS`` targets, as ``ase_thresholds``', each
    ``servo.max_lead``."""
    del output
    runs = [(sensor, sensing, fraction, {"threshold_px": threshold, "max_lead": lead})
            for sensor, sensing, fraction, threshold, leads in LEAD_CELLS for lead in leads]
    return _termination_cells(runs, quick, progress, "anti_windup")


def render_anti_windup(numbers: dict) -> list[tuple[str, str]]:
    rows = [_goal_row(cell, ("threshold_px", "max_lead"), depth=False)
            for cell in numbers["cells"].values()]
    return [
        ("title", "## Anti-windup: the command's lead on the robot bounded (issue 27)"),
        ("setup", f"`{SCENE}`, the RGB-D contour, {numbers['targets']} of spatial_targets' "
                  "targets, as `ase_thresholds`, with `servo.max_lead` (x the initial "
                  "amplitudes: 15 mm and 5 deg; none, the default, is the paper's "
                  "integration: the rendered rows without it are `ase_thresholds`' at the "
                  "same threshold, the projected `occlusions`'). Columns and goal as "
                  "there."),
        ("table", table(["sensor", "sensing", "hidden at target", "ASE threshold px",
                         "max lead", "success", "statuses", "median its", "median mm",
                         "median mrad", "max mm", "max mrad", "median shape mm",
                         "max shape mm", "wrong verdicts", "goal"], rows)),
    ]


EXPERIMENTS = (Experiment("depth_bounds", depth_bounds, render_depth_bounds),
               Experiment("ase_thresholds", ase_thresholds, render_ase_thresholds),
               Experiment("anti_windup", anti_windup, render_anti_windup))
