"""How far the rendered camera's contour can be trusted, scene by scene (``camera_errors``):
at a scene's target and at seeded poses near it, the contour extracted from the rendered
image against the projected sensor's (the exact projection of the object's points, the
exact depths) at the same pose. The servo records its target with the same camera, so what
it cannot tell from motion is that error's change between nearby poses; the error itself
is the systematic part (a silhouette where the projection draws a face, a surface where
it draws a centre line). Each with the camera's pixels as a renderer samples them and the
outline on their boundary and the depths the nearest in a window, and with the camera
supersampled 2 x 2 (a real sensor's pixel area), the outline on the image's edges
(sub-pixel) and the depths the object's own inside it (issue 27). And what the
error does to the servo in space: the rendered RGB-D servo with each sensing, and the
pixel one with the largest-sample bound of its termination at the projected sensor's
(2 px) too."""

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
from benchmarks.experiments.spatial import (
    MAX_ITERATIONS,
    MAX_ROTATION,
    MAX_TRANSLATION,
    SPATIAL_SCENES,
    VISION_POSES,
    VISION_REACH,
    spatial_cell,
    spatial_offsets,
    vision_resolution,
)

#: camera_errors' scenes: (scene, robot or None for the scenario's, contour): every
#: scene the rendered sensor serves, spatial ones with the RGB-D contour.
CAMERA_SCENES = (
    ("plate_6dof", None, "rgbd"), ("cable_3d", None, "rgbd"), ("sponge_6dof", None, "rgbd"),
    ("box_arm", None, "2d"), ("cable", "arm", "2d"), ("cable", "gantry", "2d"),
    ("sponge", None, "2d"), ("sponge_arm", None, "2d"))
#: The sensings compared: name -> (settings of the scene, settings of the rendered sensor).
SENSINGS = {
    "pixel": ((), ()),
    "2x2, sub-pixel, inward": (("camera.supersampling=2",),
                               ("sensor.edges=subpixel", "sensor.depth=inward")),
}
#: The servo's scenes: scene -> (its share of 20 targets, their bounds), spatial_targets'.
SERVO_SCENES = {"plate_6dof": (1.0, (MAX_TRANSLATION, MAX_ROTATION)), **SPATIAL_SCENES}
#: The servo cells per scene: (sensing, the termination's largest-sample bound px; None:
#: the rendered sensor's own), the tighter bound on the deformables.
SERVO_CELLS = (("pixel", None), ("pixel", 2.0), ("2x2, sub-pixel, inward", None))


def camera_errors(output: Path, quick: bool, progress: bool) -> dict:
    """``vision_resolution`` of the rendered camera on every scene of ``CAMERA_SCENES``
    with each sensing of ``SENSINGS``; the rendered RGB-D servo (adaptive) in space over
    spatial_targets' targets (``SERVO_SCENES``), each cell of ``SERVO_CELLS``."""
    del output
    poses = 1 if quick else VISION_POSES
    looks = [(look, sensing) for look in CAMERA_SCENES for sensing in SENSINGS]
    numbers = {"poses": poses, "reach": list(VISION_REACH), "scenes": {}, "servo": {}}
    for (scene, robot, contour), sensing in tqdm(looks[:2] if quick else looks,
                                                 desc="camera_errors", disable=not progress):
        settings, own = SENSINGS[sensing]
        numbers["scenes"][f"{scene}/{robot or 'default'}/{contour}/{sensing}"] = {
            "sensing": sensing, **vision_resolution(
                "rendered", poses, settings=settings, sensor_settings=own, scene=scene,
                contour=contour, robot=robot)}
    cells = [(scene, sensing, bound) for scene in SERVO_SCENES
             for sensing, bound in SERVO_CELLS if bound is None or scene in SPATIAL_SCENES]
    for scene, sensing, bound in tqdm(cells[:1] if quick else cells,
                                      desc="camera_errors servo", disable=not progress):
        share, reach = SERVO_SCENES[scene]
        offsets = spatial_offsets(default_scenario(scene), 1 if quick else round(20 * share),
                                  bounds=reach)
        settings, own = SENSINGS[sensing]
        bounded = () if bound is None else (f"servo.max_sample_error_px={bound}",)
        scenario = default_scenario(
            scene, "servo.contour=rgbd", "servo.step_policy=adaptive", *settings, *own,
            *bounded, f"max_iterations={40 if quick else MAX_ITERATIONS['rendered']}",
            sensor="rendered")
        cell = spatial_cell(scenario, offsets)
        numbers["servo"][f"{scene}/{sensing}/{bound}"] = {
            "scene": scene, "sensing": sensing, "bound_px": scenario.sample_error_bound(),
            **cell, "mm_per_px": _mm_per_px(cell["rows"])}
    return numbers


def _mm_per_px(rows: list[dict]) -> float | None:
    """The median over runs of the true shape error (max, mm) per px of the final largest
    sample error: how much shape a pixel of the camera's worst sample is worth."""
    ratios = [row["final_shape_error_mm"]["max"] / row["final_max_sample_error_px"]
              for row in rows if row.get("final_shape_error_mm") is not None
              and row.get("final_max_sample_error_px")]
    return float(np.median(ratios)) if ratios else None


def render_camera_errors(numbers: dict) -> list[tuple[str, str]]:
    rows = [[figures["scene"], figures["robot"], figures["contour"], figures["sensing"],
             f"{figures['median_error_px']:.3f}", f"{figures['median_largest_error_px']:.2f}",
             f"{figures['median_change_px']:.3f}", f"{figures['p90_change_px']:.3f}",
             f"{figures['median_largest_change_px']:.2f}",
             count_fmt(figures["median_depth_error_mm"], 1),
             count_fmt(figures.get("median_surface_depth_error_mm"), 2),
             count_fmt(figures["median_depth_change_mm"], 2)]
            for figures in numbers["scenes"].values()]
    reach_mm, reach_mrad = (1e3 * value for value in numbers["reach"])
    return [
        ("title", "## The rendered camera's contour against the exact projection"),
        ("setup", f"Every scene the rendered sensor serves, at its target and at "
                  f"{numbers['poses']} seeded poses within {reach_mm:g} mm and "
                  f"{reach_mrad:g} mrad per axis of it: the contour extracted from the "
                  "rendered image against the projected sensor's at the same pose (the "
                  "exact projection of the object's points, and their exact depths). The "
                  "error: its ASE (px, median over the poses) and its largest sample (px, "
                  "median over the poses); the change: that error's change from the "
                  "target's, which the servo cannot tell from motion (the target is recorded "
                  "by the same camera), median and p90 of its ASE and its largest sample; "
                  "the depths (RGB-D): RMS over the samples, median over the poses, against "
                  "the projection's (its samples' depths) and against the object's true "
                  "surface along the camera's own sample rays (a plate's top face, a "
                  "cable's front; none for the sponge, whose silhouette is not its top "
                  "face). Sensing `pixel`: the camera's pixels as the renderer samples them "
                  "(at their centres), the outline on the segmented pixels' boundary, the "
                  "nearest depth in a 5 x 5 window (the default); `2x2, sub-pixel, inward`: "
                  "`camera.supersampling: 2` (each pixel the average of 2 x 2 samples, as a "
                  "real sensor's pixel area), `sensor.edges: subpixel` (each outline point "
                  "on the image's edge) and `sensor.depth: inward` (the object's own depths "
                  "inside the outline, extrapolated to it)."),
        ("table", table(["scene", "robot", "contour", "sensing", "error ASE px",
                         "error largest px",
                         "change ASE px", "change p90 px", "change largest px",
                         "depth error mm", "surface depth error mm", "depth change mm"],
                        rows)),
        ("servo_setup", "The rendered RGB-D servo (adaptive, the default profile) in space, "
                        "over the targets of `spatial_targets`, with each sensing, its "
                        "termination's largest-sample bound the rendered sensor's own (and, "
                        "on the deformables, the projected sensor's too); success as there; "
                        "the true shape error (the largest distance of one of the object's "
                        "points from where it was at the target) and the gripper's pose "
                        "error of the successes; mm per px: the median over every run of its "
                        "final shape error per px of its final largest sample error."),
        ("servo", table(["scene", "sensing", "largest-sample bound px", "success",
                         "median its", "median shape error mm", "largest shape error mm",
                         "median position error mm", "median rotation error mrad",
                         "mm per px"],
                        [[cell["scene"], cell["sensing"], f"{cell['bound_px']:g}",
                          success_text(cell),
                          count_fmt(cell["median_iterations"]),
                          count_fmt(cell["median_shape_error_mm"], 1),
                          count_fmt(cell["max_shape_error_mm"], 1),
                          count_fmt(cell["median_position_error_mm"], 1),
                          count_fmt(cell["median_rotation_error_mrad"]),
                          count_fmt(cell["mm_per_px"], 1)]
                         for cell in numbers["servo"].values()])),
    ]


#: spatial_thresholds' cells: (sensor, its sensing: None for the projected sensor, ASE
#: thresholds px). The deformables' scenes take the paper's 1 px; their sensing floors
#: (camera_errors: the change p90, 0.013-0.041 px sharp) leave room far below it.
THRESHOLD_CELLS = (("projected", None, (0.3, 0.1)),
                   ("rendered", "2x2, sub-pixel, inward", (0.3, 0.1)))


def spatial_thresholds(output: Path, quick: bool, progress: bool) -> dict:
    """The RGB-D servo (adaptive) on the deformables in space (``SPATIAL_SCENES``) over
    spatial_targets' targets, each cell of ``THRESHOLD_CELLS`` at each threshold."""
    del output
    cells = [(scene, sensor, sensing, threshold) for scene in SPATIAL_SCENES
             for sensor, sensing, thresholds in THRESHOLD_CELLS for threshold in thresholds]
    numbers = {"cells": {}}
    for scene, sensor, sensing, threshold in tqdm(cells[:1] if quick else cells,
                                                  desc="spatial_thresholds",
                                                  disable=not progress):
        share, reach = SERVO_SCENES[scene]
        offsets = spatial_offsets(default_scenario(scene), 1 if quick else round(20 * share),
                                  bounds=reach)
        settings, own = SENSINGS[sensing] if sensing else ((), ())
        scenario = default_scenario(
            scene, "servo.contour=rgbd", "servo.step_policy=adaptive", *settings, *own,
            f"servo.ase_threshold={threshold}",
            f"max_iterations={40 if quick else MAX_ITERATIONS[sensor]}", sensor=sensor)
        numbers["cells"][f"{scene}/{sensor}/{sensing}/{threshold}"] = {
            "scene": scene, "sensor": sensor, "sensing": sensing, "threshold_px": threshold,
            **spatial_cell(scenario, offsets)}
    return numbers


def render_spatial_thresholds(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["scene"], cell["sensor"], cell["sensing"] or "-",
             f"{cell['threshold_px']:g}", success_text(cell),
             count_fmt(cell["median_iterations"]), count_fmt(cell["p90_iterations"]),
             count_fmt(cell["median_shape_error_mm"], 1),
             count_fmt(cell["max_shape_error_mm"], 1),
             count_fmt(cell["median_position_error_mm"], 1),
             count_fmt(cell["median_rotation_error_mrad"])]
            for cell in numbers["cells"].values()]
    return [
        ("title", "## The ASE threshold on the deformables in space (issue 27)"),
        ("setup", "The RGB-D servo (adaptive) on `cable_3d` and `sponge_6dof` over "
                  "`spatial_targets`' targets, as there, with each `servo.ase_threshold` "
                  "(the scenes' own: 1 px, whose rows are `spatial_targets`' projected RGB-D "
                  "adaptive cells and `camera_errors`' sharp servo cells); the projected "
                  "sensor and the rendered camera with `camera_errors`' sharp sensing. "
                  "Success as there; the true shape error (the largest distance of one of "
                  "the object's points from where it was at the target) and the gripper's "
                  "pose error of the successes."),
        ("table", table(["scene", "sensor", "sensing", "ASE threshold px", "success",
                         "median its", "p90 its", "median shape error mm",
                         "largest shape error mm", "median position error mm",
                         "median rotation error mrad"], rows)),
    ]


EXPERIMENTS = (Experiment("camera_errors", camera_errors, render_camera_errors),
               Experiment("spatial_thresholds", spatial_thresholds,
                          render_spatial_thresholds))
