"""A cable behind a bar (issue 27): ``occlusions``' bar, coming in mid-run, across the
planar cable and cable_3d, the rendered camera telling the hidden samples by depth
against the cable's own (``sensor.occlusions: depth``, systems/occluded_centre_line.py)
and the servo completing them (``servo.occlusion: complete``). Without the detection
every frame with the cable cut in two is rejected; the unoccluded cells are the same
runs with nothing in front (the plain extraction)."""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from benchmarks.experiments.common import Experiment, count_fmt, default_scenario, table
from benchmarks.experiments.occlusions import (
    _cell,
    _occluded_rows,
    _targets_seen,
    outcome_columns,
)
from benchmarks.experiments.spatial import SPATIAL_SCENES, spatial_offsets

TARGETS = 10
#: (scene, contour, its targets' bounds: None for spatial_targets' own) and the shares of
#: the target contour the bar hides.
SCENES = (("cable", "2d", (0.07, 0.5)), ("cable_3d", "rgbd", None))
FRACTIONS = (0.0, 0.2, 0.3)
MAX_ITERATIONS = 600


def cable_occlusions(output: Path, quick: bool, progress: bool) -> dict:
    """Each scene of ``SCENES`` over ``TARGETS`` targets, the rendered camera with the
    detection, at each share of ``FRACTIONS`` hidden at the target."""
    from benchmarks.target_sweep import sweep_offsets

    del output
    count = 1 if quick else TARGETS
    cells = [(scene, contour, bounds, fraction) for scene, contour, bounds in SCENES
             for fraction in FRACTIONS]
    numbers = {"targets": count, "cells": {}}
    seen = {}
    for scene, contour, bounds, fraction in tqdm(cells[:1] if quick else cells,
                                                 desc="cable_occlusions",
                                                 disable=not progress):
        if scene not in seen:
            offsets = sweep_offsets(count, 2026, *bounds) if bounds else spatial_offsets(
                default_scenario(scene), count, bounds=SPATIAL_SCENES[scene][1])
            seen[scene] = offsets, _targets_seen(scene, offsets)
        offsets, targets = seen[scene]
        scenario = default_scenario(
            scene, f"servo.contour={contour}", "servo.occlusion=complete",
            "sensor.occlusions=depth", f"max_iterations={40 if quick else MAX_ITERATIONS}",
            sensor="rendered")
        rows, hidden = _occluded_rows(scenario, offsets, targets, fraction)
        numbers["cells"][f"{scene}/{fraction:g}"] = {
            "scene": scene, "contour": contour, "fraction": fraction, **_cell(rows, hidden)}
    return numbers


def render_cable_occlusions(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["scene"], cell["contour"], f"{cell['fraction']:.0%}", *outcome_columns(cell),
             count_fmt(cell["median_final_hidden"] and 100 * cell["median_final_hidden"]),
             count_fmt(cell.get("median_final_found_hidden") and
                       100 * cell["median_final_found_hidden"]),
             count_fmt(cell["median_iterations"]),
             count_fmt(cell["median_shape_error_mm"], 1),
             count_fmt(cell["max_shape_error_mm"], 1)]
            for cell in numbers["cells"].values()]
    return [
        ("title", "## A cable behind a bar (issue 27)"),
        ("setup", f"The planar `cable` (the arm, {numbers['targets']} planar targets: |dx|, "
                  "|dy| up to 70 mm, |dtheta| up to 0.5 rad) and `cable_3d` (as many of "
                  "spatial_targets' targets, the RGB-D contour), the rendered camera with "
                  "`sensor.occlusions: depth` and `servo.occlusion: complete`, the adaptive "
                  "step; `occlusions`' bar (long across the cable: along x over the planar "
                  "cable, along y over cable_3d) in at 0.3 s, stopped where it hides the "
                  "given share of the target's samples. Hidden %: at the end, by the "
                  "projection (true) and as the camera found it (medians); the true shape "
                  "error of the converged runs (the largest distance of one of the cable's "
                  "points from where it was at the target, hidden part included)."),
        ("table", table(["scene", "contour", "hidden at target", "success", "statuses",
                         "true hidden % at end", "found hidden % at end", "median its",
                         "median shape mm", "max shape mm"], rows)),
    ]


EXPERIMENTS = (Experiment("cable_occlusions", cable_occlusions, render_cable_occlusions),)
