"""Occlusions (issue 27): a bar crosses the camera's view after the initialisation and stays
where it hides a share of the plate's outline at the target; the servo completes the
hidden samples from its PCA window (``servo.occlusion: complete``) or holds on every
partial frame (``hold``, the paper's loop). plate_6dof, spatial_targets' targets, the
projected sensor (the hidden samples known exactly: what the servo does with them, apart
from how a camera would find them), 2-D and RGB-D contours."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.common import Experiment, count_fmt, default_scenario, table
from benchmarks.experiments.spatial import spatial_offsets
from diagrams.occluder import OccluderConfig
from systems.contour_depth import curve_depths
from systems.occluder import hidden_by_box

SCENE = "plate_6dof"
FRACTIONS = (0.0, 0.1, 0.2, 0.3)
CONTOURS = ("2d", "rgbd")
TARGETS = 20
MAX_ITERATIONS = {"projected": 1500, "rendered": 600}
#: The rendered cells: the RGB-D contour, unoccluded and at the largest share, the
#: camera telling its hidden samples by depth (sensor.occlusions depth).
RENDERED_FRACTIONS = (0.0, 0.3)
#: The bar: long along y, it comes in along -x, at this share of the way from the plate's
#: centre to the camera; in after the M = 8 initial frames (0.27 s), 0.5 s on its way.
BAR_SIZE = (0.04, 0.6, 0.04)
BAR_SHARE = 0.4
BAR_TRAVEL = 0.5
BAR_START_TIME, BAR_DURATION = 0.3, 0.5
#: A run "converged" further than this from the target pose is a wrong verdict.
WRONG_MM, WRONG_MRAD = 10.0, 60.0


def bar_for(camera, contour: np.ndarray, points: np.ndarray, fraction: float,
            step: float = 1e-3) -> tuple[OccluderConfig, float]:
    """The bar that hides at least ``fraction`` of the samples of ``contour`` (2K, the
    target's 2-D contour, whose outline points are ``points``, N x 3): moved in from +x
    in ``step``s, the first position that does; and the share it hides there."""
    uv = np.asarray(contour, dtype=float).reshape(-1, 2)
    depths = curve_depths(camera, uv, points, True)
    centre = points.mean(axis=0)
    base = centre + BAR_SHARE * (camera.X_WC.translation() - centre)
    half = 0.5 * np.asarray(BAR_SIZE)
    for shift in np.arange(BAR_TRAVEL, -BAR_TRAVEL, -step):
        end = base + [shift, 0.0, 0.0]
        hidden = float(np.mean(hidden_by_box(camera, uv, depths, end, half)))
        if hidden >= fraction:
            start = end + [BAR_TRAVEL, 0.0, 0.0]
            return OccluderConfig(list(BAR_SIZE), start.tolist(), end.tolist(),
                                  BAR_START_TIME, BAR_DURATION), hidden
    raise ValueError(f"no position of the bar hides {fraction:.0%} of the target contour")


def _cell(rows: list[dict], hidden: list[float]) -> dict:
    from benchmarks.target_sweep import status_counts, summarize

    converged = [row for row in rows if row["status"] == "converged"]
    sizes = np.array([[1e3 * np.linalg.norm(row["final_pose_error"][:3]),
                       1e3 * np.linalg.norm(row["final_pose_error"][3:])]
                      for row in converged]).reshape(-1, 2)
    final = [row["occlusion"].get("final_true_hidden_fraction",
                                  row["occlusion"].get("final_hidden_fraction"))
             for row in rows if row.get("occlusion")]
    found = [row["occlusion"]["final_hidden_fraction"] for row in rows
             if row.get("occlusion") and "final_true_hidden_fraction" in row["occlusion"]]
    return {**summarize(rows), "rows": rows, "statuses": status_counts(rows),
            "target_hidden": hidden,
            "median_final_hidden": float(np.median(final)) if final else None,
            # What a camera found hidden at the end (rendered: the projection knows the
            # truth, above), median.
            "median_final_found_hidden": float(np.median(found)) if found else None,
            "max_hidden": max((row["occlusion"].get("max_true_hidden_fraction",
                                                    row["occlusion"].get("max_hidden_fraction"))
                               for row in rows if row.get("occlusion")), default=None),
            "median_position_mm": float(np.median(sizes[:, 0])) if len(sizes) else None,
            "median_rotation_mrad": float(np.median(sizes[:, 1])) if len(sizes) else None,
            "max_position_mm": float(np.max(sizes[:, 0])) if len(sizes) else None,
            "max_rotation_mrad": float(np.max(sizes[:, 1])) if len(sizes) else None,
            "wrong_verdicts": int(np.sum((sizes[:, 0] > WRONG_MM) |
                                         (sizes[:, 1] > WRONG_MRAD)))}


def occlusions(output: Path, quick: bool, progress: bool) -> dict:
    """plate_6dof over ``TARGETS`` of spatial_targets' targets: each contour of
    ``CONTOURS`` x each share of ``FRACTIONS`` hidden at the target, completed; and the
    largest share with ``hold``."""
    from benchmarks.cluster import run_cases, scenario_job
    from benchmarks.target_sweep import sweep_row
    from diagrams.station import make_station, record_target

    del output
    count = 1 if quick else TARGETS
    base = default_scenario(SCENE)
    offsets = spatial_offsets(base, count)
    camera = make_station(base, tracking=False).camera
    recorded = [record_target(base, base.target_pose(offset)) for offset in offsets]
    cells = [("projected", contour, fraction, "complete") for contour in CONTOURS
             for fraction in FRACTIONS]
    cells += [("projected", contour, FRACTIONS[-1], "hold") for contour in CONTOURS]
    cells += [("rendered", "rgbd", fraction, "complete") for fraction in RENDERED_FRACTIONS]
    numbers = {"targets": count, "bar": {"size": list(BAR_SIZE), "share": BAR_SHARE,
                                         "start_time": BAR_START_TIME,
                                         "duration": BAR_DURATION}, "cells": {}}
    for sensor, contour, fraction, occlusion in tqdm(
            cells[:2] if quick else cells, desc="occlusions", disable=not progress):
        vision = ("sensor.occlusions=depth",) if sensor == "rendered" else ()
        scenario = default_scenario(SCENE, f"servo.contour={contour}",
                                    f"servo.occlusion={occlusion}", *vision,
                                    f"max_iterations={40 if quick else MAX_ITERATIONS[sensor]}",
                                    sensor=sensor)
        jobs, hidden = [], []
        for j, (offset, target) in enumerate(zip(offsets, recorded, strict=True)):
            bar = None
            if fraction > 0:
                bar, share = bar_for(camera, target.contour,
                                     np.asarray(target.object_points).reshape(-1, 3), fraction)
                hidden.append(share)
            jobs.append(scenario_job(dataclasses.replace(scenario, occluder=bar), j, offset))
        rows = run_cases(sweep_row, jobs, False, "targets")
        numbers["cells"][f"{sensor}/{contour}/{fraction:g}/{occlusion}"] = {
            "sensor": sensor, "contour": contour, "fraction": fraction,
            "occlusion": occlusion, **_cell(rows, hidden)}
    return numbers


def _statuses(cell: dict) -> str:
    return ", ".join(f"{n} {status}" for status, n in cell["statuses"].items())


def render_occlusions(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell.get("sensor", "projected"), cell["contour"], f"{cell['fraction']:.0%}",
             cell["occlusion"], f"{cell['successes']}/{cell['runs']}", _statuses(cell),
             count_fmt(cell["median_final_hidden"] and 100 * cell["median_final_hidden"]),
             count_fmt(cell.get("median_final_found_hidden") and
                       100 * cell["median_final_found_hidden"]),
             count_fmt(cell["max_hidden"] and 100 * cell["max_hidden"]),
             count_fmt(cell["median_iterations"]),
             count_fmt(cell["median_position_mm"], 2), count_fmt(cell["median_rotation_mrad"], 1),
             count_fmt(cell["max_position_mm"], 2), count_fmt(cell["max_rotation_mrad"], 1),
             cell["wrong_verdicts"]]
            for cell in numbers["cells"].values()]
    bar = numbers["bar"]
    return [
        ("title", "## Occlusions: a bar across the view (issue 27)"),
        ("setup", f"`{SCENE}`, {numbers['targets']} of spatial_targets' targets, the projected "
                  "sensor (which samples are hidden is known exactly: this measures what the "
                  "servo does with a partial contour, not how a camera finds one) and the "
                  "rendered camera telling its hidden samples by depth (`sensor.occlusions: "
                  "depth`, systems/occluded_outline.py: found hidden, its median share at "
                  "the end), the adaptive step. A bar "
                  f"{' x '.join(f'{1e3 * s:g}' for s in bar['size'])} mm, "
                  f"{bar['share']:.0%} of the way from the plate to the camera, comes in at "
                  f"t = {bar['start_time']:g} s (after the initial motions) over "
                  f"{bar['duration']:g} s and stays where it hides the given share of the "
                  "target contour's samples. `complete`: the hidden samples filled from the "
                  "PCA window's model, the ASE on the seen ones (`servo.occlusion: "
                  "complete`, systems/occlusion.py); `hold`: the paper's loop, no contour "
                  "while any sample is hidden. Hidden %: of the K samples at the end "
                  "(median) and at any frame (max); pose errors of the converged runs; a "
                  f"wrong verdict is a run converged more than {WRONG_MM:g} mm or "
                  f"{WRONG_MRAD:g} mrad from the target pose."),
        ("table", table(["sensor", "contour", "hidden at target", "servo.occlusion", "success",
                         "statuses", "median hidden % at end", "found hidden % at end",
                         "max hidden %",
                         "median its", "median mm", "median mrad", "max mm", "max mrad",
                         "wrong verdicts"], rows)),
    ]


EXPERIMENTS = (Experiment("occlusions", occlusions, render_occlusions),)
