"""Occlusions (issue 27): a bar crosses the camera's view after the initialisation and stays
where it hides a share of the plate's outline at the target; the servo completes the
hidden samples from its PCA window (``servo.occlusion: complete``) or holds on every
partial frame (``hold``, the paper's loop). plate_6dof over spatial_targets' targets, the
projected sensor (the hidden samples known exactly: what the servo does with them, apart
from how a camera would find them) with 2-D and RGB-D contours and the rendered camera
finding them by depth; the planar box (the gantry) over planar targets."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.cameras import SENSINGS
from benchmarks.experiments.common import Experiment, count_fmt, default_scenario, table
from benchmarks.experiments.spatial import spatial_offsets
from diagrams.occluder import OccluderConfig
from systems.contour_depth import curve_depths
from systems.occluder import hidden_by_box

SCENE = "plate_6dof"
#: The planar scene and its targets' bounds (m, rad: those of the planar sweeps).
PLANAR_SCENE, PLANAR_BOUNDS = "box", (0.08, 0.35)
FRACTIONS = (0.0, 0.1, 0.2, 0.3)
CONTOURS = ("2d", "rgbd")
TARGETS = 20
MAX_ITERATIONS = {"projected": 1500, "rendered": 600}
#: The rendered cells: the RGB-D contour, unoccluded and at the largest share, the
#: camera telling its hidden samples by depth (sensor.occlusions depth), with each of
#: camera_errors' sensings (its pixels as rendered; supersampled, sub-pixel, inward).
RENDERED_FRACTIONS = (0.0, 0.3)
RENDERED_SENSINGS = tuple(SENSINGS)
#: The bar: long along y, it comes in along -x (plate_6dof, cable_3d; the planar box's and
#: cable's, long along x, along -y: the box's long side is the one a share of 30 % needs,
#: and the cable, held along x, is crossed), at this share of the way
#: from the plate's centre to the camera; in after the M = 8 initial frames (0.27 s),
#: 0.5 s on its way.
BAR_SIZE = (0.04, 0.6, 0.04)
BAR_AXES = {SCENE: 0, PLANAR_SCENE: 1, "cable": 1, "cable_3d": 0}
BAR_SHARE = 0.4
BAR_TRAVEL = 0.5
BAR_START_TIME, BAR_DURATION = 0.3, 0.5
#: A run "converged" further than this from the target pose is a wrong verdict.
WRONG_MM, WRONG_MRAD = 10.0, 60.0


def bar_for(camera, contour: np.ndarray, points: np.ndarray, fraction: float,
            axis: int = 0, step: float = 1e-3) -> tuple[OccluderConfig, float]:
    """The bar that hides at least ``fraction`` of the samples of ``contour`` (2K, the
    target's 2-D contour, whose outline points are ``points``, N x 3): long across world
    ``axis`` (0: x, 1: y), moved in along it from + in ``step``s, the first position that
    does; and the share it hides there."""
    uv = np.asarray(contour, dtype=float).reshape(-1, 2)
    depths = curve_depths(camera, uv, points, True)
    centre = points.mean(axis=0)
    base = centre + BAR_SHARE * (camera.X_WC.translation() - centre)
    size = np.asarray(BAR_SIZE)[[0, 1, 2] if axis == 0 else [1, 0, 2]]
    direction = np.eye(3)[axis]
    for shift in np.arange(BAR_TRAVEL, -BAR_TRAVEL, -step):
        end = base + shift * direction
        hidden = float(np.mean(hidden_by_box(camera, uv, depths, end, 0.5 * size)))
        if hidden >= fraction:
            start = end + BAR_TRAVEL * direction
            return OccluderConfig(size.tolist(), start.tolist(), end.tolist(),
                                  BAR_START_TIME, BAR_DURATION), hidden
    raise ValueError(f"no position of the bar hides {fraction:.0%} of the target contour")


def _cell(rows: list[dict], hidden: list[float]) -> dict:
    from benchmarks.target_sweep import pose_error_sizes, status_counts, summarize

    converged = [row for row in rows if row["status"] == "converged"]
    sizes = 1e3 * np.array([pose_error_sizes(row["final_pose_error"])
                            for row in converged]).reshape(-1, 2)
    final = [row["occlusion"].get("final_true_hidden_fraction",
                                  row["occlusion"].get("final_hidden_fraction"))
             for row in rows if row.get("occlusion")]
    found = [row["occlusion"]["final_hidden_fraction"] for row in rows
             if row.get("occlusion") and "final_true_hidden_fraction" in row["occlusion"]]
    depths = [row["final_depth_error_mm"] for row in converged
              if row.get("final_depth_error_mm") is not None]
    return {**summarize(rows), "rows": rows, "statuses": status_counts(rows),
            "median_depth_error_mm": float(np.median(depths)) if depths else None,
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
    """plate_6dof over ``TARGETS`` of spatial_targets' targets: the projected sensor with
    each contour of ``CONTOURS`` x each share of ``FRACTIONS`` hidden at the target,
    completed, and the largest share with ``hold``; the rendered RGB-D camera at
    ``RENDERED_FRACTIONS``. The planar box over as many planar targets: unoccluded and the
    largest share, completed and held."""
    from benchmarks.target_sweep import sweep_offsets

    del output
    count = 1 if quick else TARGETS
    largest = FRACTIONS[-1]
    cells = [(SCENE, "projected", contour, fraction, "complete", None)
             for contour in CONTOURS for fraction in FRACTIONS]
    cells += [(SCENE, "projected", contour, largest, "hold", None) for contour in CONTOURS]
    cells += [(SCENE, "rendered", "rgbd", fraction, "complete", sensing)
              for sensing in RENDERED_SENSINGS for fraction in RENDERED_FRACTIONS]
    cells += [(PLANAR_SCENE, "projected", "2d", fraction, occlusion, None)
              for fraction, occlusion in ((0.0, "complete"), (largest, "complete"),
                                          (largest, "hold"))]
    targets = {SCENE: spatial_offsets(default_scenario(SCENE), count),
               PLANAR_SCENE: sweep_offsets(count, 2026, *PLANAR_BOUNDS)}
    numbers = {"targets": count, "planar_bounds": list(PLANAR_BOUNDS),
               "bar": {"size": list(BAR_SIZE), "share": BAR_SHARE,
                       "start_time": BAR_START_TIME, "duration": BAR_DURATION}, "cells": {}}
    recorded = {}
    for scene, sensor, contour, fraction, occlusion, sensing in tqdm(
            cells[:2] if quick else cells, desc="occlusions", disable=not progress):
        scene_settings, sensor_settings = SENSINGS[sensing] if sensing else ((), ())
        vision = ("sensor.occlusions=depth", *scene_settings, *sensor_settings) \
            if sensor == "rendered" else ()
        cap = 40 if quick else MAX_ITERATIONS[sensor]
        scenario = default_scenario(scene, f"servo.contour={contour}",
                                    f"servo.occlusion={occlusion}", *vision,
                                    f"max_iterations={cap}", sensor=sensor)
        if scene not in recorded:
            recorded[scene] = _targets_seen(scene, targets[scene])
        rows, hidden = _occluded_rows(scenario, targets[scene], recorded[scene], fraction)
        key = f"{scene}/{sensor}/{contour}/{fraction:g}/{occlusion}"
        numbers["cells"][key if sensing in (None, "pixel") else f"{key}/{sensing}"] = {
            "scene": scene, "sensor": sensor, "contour": contour, "fraction": fraction,
            "occlusion": occlusion, "sensing": sensing, **_cell(rows, hidden)}
    return numbers


def _targets_seen(scene: str, offsets) -> tuple:
    """The projected camera of ``scene`` and its recorded targets (contour and outline
    points) at ``offsets``."""
    from diagrams.station import make_station, record_target

    base = default_scenario(scene)
    camera = make_station(base, tracking=False).camera
    return camera, [record_target(base, base.target_pose(offset)) for offset in offsets]


def _occluded_rows(scenario, offsets, seen: tuple, fraction: float):
    """The sweep rows of ``scenario`` over ``offsets``, each with the bar that hides
    ``fraction`` of its target (none for 0), and the shares the bars hide."""
    from benchmarks.cluster import run_cases, scenario_job
    from benchmarks.target_sweep import sweep_row

    camera, targets = seen
    jobs, hidden = [], []
    for j, (offset, target) in enumerate(zip(offsets, targets, strict=True)):
        bar = None
        if fraction > 0:
            bar, share = bar_for(camera, target.contour,
                                 np.asarray(target.object_points).reshape(-1, 3), fraction,
                                 BAR_AXES[scenario.name])
            hidden.append(share)
        jobs.append(scenario_job(dataclasses.replace(scenario, occluder=bar), j, offset))
    return run_cases(sweep_row, jobs, False, "targets"), hidden


def _planar_bounds(numbers: dict) -> str:
    translation, rotation = numbers.get("planar_bounds", PLANAR_BOUNDS)
    return f"|dx|, |dy| up to {1e3 * translation:g} mm, |dtheta| up to {rotation:g} rad"


def outcome_columns(cell: dict) -> list[str]:
    """A cell's success and how its runs ended (the tables' success, statuses)."""
    return [f"{cell['successes']}/{cell['runs']}", _statuses(cell)]


def error_columns(cell: dict) -> list[str]:
    """A cell's median iterations and the converged runs' median and largest position
    (mm) and rotation (mrad) errors, as the tables print them."""
    return [count_fmt(cell["median_iterations"]),
            count_fmt(cell["median_position_mm"], 2), count_fmt(cell["median_rotation_mrad"], 1),
            count_fmt(cell["max_position_mm"], 2), count_fmt(cell["max_rotation_mrad"], 1)]


def _statuses(cell: dict) -> str:
    return ", ".join(f"{n} {status}" for status, n in cell["statuses"].items())


def render_occlusions(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell.get("scene", SCENE), cell.get("sensor", "projected"),
             cell.get("sensing") or ("pixel" if cell.get("sensor") == "rendered" else "-"),
             cell["contour"], f"{cell['fraction']:.0%}",
             cell["occlusion"], *outcome_columns(cell),
             count_fmt(cell["median_final_hidden"] and 100 * cell["median_final_hidden"]),
             count_fmt(cell.get("median_final_found_hidden") and
                       100 * cell["median_final_found_hidden"]),
             count_fmt(cell["max_hidden"] and 100 * cell["max_hidden"]), *error_columns(cell),
             count_fmt(cell.get("median_depth_error_mm"), 2), cell["wrong_verdicts"]]
            for cell in numbers["cells"].values()]
    bar = numbers["bar"]
    return [
        ("title", "## Occlusions: a bar across the view (issue 27)"),
        ("setup", f"`{SCENE}` over {numbers['targets']} of spatial_targets' targets and the "
                  f"planar `{PLANAR_SCENE}` (the gantry) over as many planar targets ("
                  f"{_planar_bounds(numbers)}), the projected "
                  "sensor (which samples are hidden is known exactly: this measures what the "
                  "servo does with a partial contour, not how a camera finds one) and the "
                  "rendered camera telling its hidden samples by depth (`sensor.occlusions: "
                  "depth`, systems/occluded_outline.py: found hidden, its median share at "
                  "the end; its hidden stretches filled from the target's outline near the "
                  "target) with each sensing of `camera_errors` (`pixel`: as rendered; "
                  "`2x2, sub-pixel, inward`: supersampled, sub-pixel edges, inward depths), "
                  "the adaptive step. A bar "
                  f"{' x '.join(f'{1e3 * s:g}' for s in bar['size'])} mm (x y z; on the box "
                  "long along x), "
                  f"{bar['share']:.0%} of the way from the plate to the camera, comes in at "
                  f"t = {bar['start_time']:g} s (after the initial motions) over "
                  f"{bar['duration']:g} s and stays where it hides the given share of the "
                  "target contour's samples. `complete`: the hidden samples filled from the "
                  "PCA window's model, the ASE on the seen ones (`servo.occlusion: "
                  "complete`, systems/occlusion.py); `hold`: the paper's loop, no contour "
                  "while any sample is hidden. Hidden %: of the K samples at the end "
                  "(median) and at any frame (max); pose errors and the RMS depth difference from "
                  "the target's (RGB-D, seen samples) of the converged runs; a "
                  f"wrong verdict is a run converged more than {WRONG_MM:g} mm or "
                  f"{WRONG_MRAD:g} mrad from the target pose."),
        ("table", table(["scene", "sensor", "sensing", "contour", "hidden at target",
                         "servo.occlusion",
                         "success", "statuses", "median hidden % at end", "found hidden % at end",
                         "max hidden %",
                         "median its", "median mm", "median mrad", "max mm", "max mrad",
                         "median depth error mm", "wrong verdicts"], rows)),
    ]


EXPERIMENTS = (Experiment("occlusions", occlusions, render_occlusions),)
