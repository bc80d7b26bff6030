"""A termination that reads the depths too (issue 27 item 4): the ASE rule met with the
object millimetres nearer or further than at the target is not convergence.
``servo.max_depth_error_mm`` bounds the RMS depth difference of the RGB-D contour from the
target's for either rule to be met; how often a bound turns a wrong end into a run that
servos on (or stalls), and what it costs, on plate_6dof over spatial_targets' targets
(``depth_bounds``): the projected sensor (exact depths) and the rendered camera (its depth
image read in a 5 x 5 window), unoccluded, and the rendered camera behind
``occlusions``' bar."""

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


def depth_bounds(output: Path, quick: bool, progress: bool) -> dict:
    """Each cell of ``CELLS`` over ``TARGETS`` targets: RGB-D, adaptive, completed
    occlusions (``occlusions``' bar where a share is hidden), each bound."""
    del output
    count = 1 if quick else TARGETS
    offsets = spatial_offsets(default_scenario(SCENE), count)
    seen = _targets_seen(SCENE, offsets)
    runs = [(sensor, sensing, fraction, bound) for sensor, sensing, fraction, bounds in CELLS
            for bound in bounds]
    numbers = {"targets": count, "cells": {}}
    for sensor, sensing, fraction, bound in tqdm(runs[:1] if quick else runs,
                                                 desc="depth_bounds", disable=not progress):
        settings = ["servo.contour=rgbd", "servo.occlusion=complete",
                    f"max_iterations={40 if quick else MAX_ITERATIONS[sensor]}"]
        if sensor == "rendered":
            settings += ["sensor.occlusions=depth", *(part for parts in SENSINGS[sensing]
                                                      for part in parts)]
        if bound is not None:
            settings.append(f"servo.max_depth_error_mm={bound}")
        scenario = default_scenario(SCENE, *settings, sensor=sensor)
        rows, hidden = _occluded_rows(scenario, offsets, seen, fraction)
        key = f"{sensor}/{fraction:g}/{bound}"
        numbers["cells"][key if sensing in (None, "pixel") else f"{key}/{sensing}"] = {
            "sensor": sensor, "sensing": sensing, "fraction": fraction, "bound_mm": bound,
            **_cell(rows, hidden)}
    return numbers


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


EXPERIMENTS = (Experiment("depth_bounds", depth_bounds, render_depth_bounds),)
