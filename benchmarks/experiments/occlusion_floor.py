"""How well the rendered camera places the samples it sees behind a bar (issue 27): the
seen samples of a frame behind ``occlusions``' bar against the same pose's unoccluded
contour, with the hidden stretches filled from the last outline seen whole (a few
millimetres away: where the bar came in) or from the target's own outline, at poses near
the target (``occlusion_floor``). What a seen sample is off there, the servo cannot tell
from the object's motion: it is the floor the termination meets behind the bar."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.cameras import SENSINGS
from benchmarks.experiments.common import Experiment, count_fmt, default_scenario, table
from benchmarks.experiments.occlusions import BAR_AXES, SCENE, _targets_seen, bar_for
from benchmarks.experiments.spatial import spatial_offsets

TARGETS = 20
SHARE = 0.3
#: How far (mm; and 6 mrad per mm of turn, per axis) from the target the frames are.
NEAR_MM = (0.3, 2.0)
#: How far (mm, alike) from that pose the last outline seen whole was.
LAST_WHOLE_MM = 5.0
FILLINGS = ("last whole outline", "target's outline")
SEED = 2027


def _offset(rng, size_mm: float) -> np.ndarray:
    """A seeded pose change of about ``size_mm`` mm and 6 ``size_mm`` mrad (per axis
    size / sqrt(3))."""
    scale = 1e-3 * size_mm / np.sqrt(3.0)
    return np.concatenate([rng.normal(size=3) * scale, rng.normal(size=3) * 6.0 * scale])


class _Camera:
    """The rendered station of a scenario under fixed poses: its images and the contour
    extractor's grasp point there."""

    def __init__(self, scenario):
        from diagrams.station import OpenLoop, make_station

        self.scenario = scenario
        self.loop = OpenLoop(make_station(scenario, tracking=False), 0)
        self.extractor = self.loop.station.diagram.GetSubsystemByName("contour_extractor")

    def look(self, offset, settle: float = 0.0) -> tuple:
        """(rgb, depth, grasp point) with the gripper at target ``offset``."""
        self.loop.move_to(self.scenario.target_pose(offset), self.scenario.settle_time + settle)
        diagram, context = self.loop.station.diagram, self.loop.context
        grasp = self.extractor.get_grasp_point_input_port().Eval(
            self.extractor.GetMyContextFromRoot(context))
        return (np.array(diagram.GetOutputPort("color_image").Eval(context).data),
                np.array(diagram.GetOutputPort("depth_image").Eval(context).data),
                np.array(grasp))


def seen_errors(contour: np.ndarray, truth: np.ndarray, num_samples: int) -> tuple:
    """The seen samples' ASE (as the servo's, ``average_sample_error``) and largest error
    (px) of ``contour`` (hidden samples NaN) against ``truth``, and the share hidden."""
    from systems.contour_window import average_sample_error

    uv = np.asarray(contour).reshape(num_samples, 2)
    seen = np.all(np.isfinite(uv), axis=1)
    if not seen.any():
        return float("nan"), float("nan"), 1.0
    full = np.where(seen[:, None], uv, 0.0).ravel()
    errors = np.linalg.norm(uv[seen] - np.asarray(truth).reshape(num_samples, 2)[seen], axis=1)
    return (average_sample_error(full, np.asarray(truth), num_samples, seen),
            float(errors.max()), float(1.0 - seen.mean()))


def occlusion_floor(output: Path, quick: bool, progress: bool) -> dict:
    """For each sensing and each of ``TARGETS`` targets: the target's outline, and at
    each distance of ``NEAR_MM`` from it a frame behind the bar (hiding ``SHARE`` of the
    target), the same pose unoccluded, and the last whole outline ``LAST_WHOLE_MM``
    further; the seen samples' errors with each filling."""
    from diagrams.sensors import BLUE_HSV, DEPTH_RANGE
    from systems.occluded_outline import TargetOutline, extract_occluded_contour

    del output
    count = 2 if quick else TARGETS
    offsets = spatial_offsets(default_scenario(SCENE), count)
    camera, targets = _targets_seen(SCENE, offsets)
    numbers = {"targets": count, "share": SHARE, "near_mm": list(NEAR_MM),
               "last_whole_mm": LAST_WHOLE_MM, "cells": {}}
    for sensing in tqdm(SENSINGS, desc="occlusion_floor", disable=not progress):
        scene_settings, sensor_settings = SENSINGS[sensing]
        edges = "subpixel" if "sensor.edges=subpixel" in sensor_settings else "pixel"
        scenario = default_scenario(SCENE, "servo.contour=rgbd", "sensor.occlusions=depth",
                                    *scene_settings, *sensor_settings, sensor="rendered")
        K = scenario.servo.num_samples

        def extracted(view, previous=None, target=None, K=K, edges=edges):
            return extract_occluded_contour(*view[:2], view[2], K, *BLUE_HSV, DEPTH_RANGE,
                                            previous, edges=edges, target=target)

        rng = np.random.default_rng(SEED)
        rows = {(near, filling): [] for near in NEAR_MM for filling in FILLINGS}
        free = _Camera(scenario)
        for offset, recorded in zip(offsets, targets, strict=True):
            bar, _ = bar_for(camera, recorded.contour,
                             np.asarray(recorded.object_points).reshape(-1, 3), SHARE,
                             BAR_AXES[SCENE])
            whole, _, memory, _ = extracted(free.look(offset))
            target = None if memory is None else TargetOutline(memory[0], whole.reshape(K, 2))
            barred = _Camera(dataclasses.replace(scenario, occluder=bar))
            for near in NEAR_MM:
                pose = np.asarray(offset) + _offset(rng, near)
                last = extracted(free.look(pose + _offset(rng, LAST_WHOLE_MM)))[2]
                truth = extracted(free.look(pose))[0]
                view = barred.look(pose, bar.start_time + bar.duration)
                for filling, told in zip(FILLINGS, (None, target), strict=True):
                    rows[near, filling].append(
                        seen_errors(extracted(view, last, told)[0], truth, K))
        for (near, filling), values in rows.items():
            values = np.array(values)
            numbers["cells"][f"{sensing}/{near:g}/{filling}"] = {
                "sensing": sensing, "near_mm": near, "filling": filling,
                "rows": values.tolist(),
                "median_ase_px": float(np.nanmedian(values[:, 0])),
                "p90_ase_px": float(np.nanpercentile(values[:, 0], 90)),
                "median_largest_px": float(np.nanmedian(values[:, 1])),
                "max_largest_px": float(np.nanmax(values[:, 1])),
                "median_hidden": float(np.nanmedian(values[:, 2]))}
    return numbers


def render_occlusion_floor(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["sensing"], f"{cell['near_mm']:g}", cell["filling"],
             count_fmt(100 * cell["median_hidden"]), count_fmt(cell["median_ase_px"], 3),
             count_fmt(cell["p90_ase_px"], 3), count_fmt(cell["median_largest_px"], 2),
             count_fmt(cell["max_largest_px"], 2)]
            for cell in numbers["cells"].values()]
    return [
        ("title", "## Behind the bar: what the seen samples are off (issue 27)"),
        ("setup", f"`{SCENE}`'s rendered RGB-D camera with each sensing of `camera_errors`, "
                  f"{numbers['targets']} of spatial_targets' targets, `occlusions`' bar "
                  f"hiding {numbers['share']:.0%} of each target contour: a frame behind "
                  "the bar at a seeded pose this far from the target (mm, and 6 mrad per "
                  "mm of turn per axis), its seen samples against the same pose's "
                  "unoccluded contour, the hidden stretches filled from the last outline "
                  f"seen whole ({numbers['last_whole_mm']:g} mm further: where the bar "
                  "came in) or from the target's own outline (`TargetOutline`). ASE of "
                  "the seen samples (px, as the servo's termination reads it; median and "
                  "p90 over the targets) and their largest error (px, median and max)."),
        ("table", table(["sensing", "from the target mm", "filled from", "hidden %",
                         "median ASE px", "p90 ASE px", "median largest px",
                         "max largest px"], rows)),
    ]


EXPERIMENTS = (Experiment("occlusion_floor", occlusion_floor, render_occlusion_floor),)
