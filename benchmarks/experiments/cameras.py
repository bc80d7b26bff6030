"""How far the rendered camera's contour can be trusted, scene by scene (``camera_errors``):
at a scene's target and at seeded poses near it, the contour extracted from the rendered
image against the projected sensor's (the exact projection of the object's points, the
exact depths) at the same pose. The servo records its target with the same camera, so what
it cannot tell from motion is that error's change between nearby poses; the error itself
is the systematic part (a silhouette where the projection draws a face, a surface where
it draws a centre line). And what that error does to the servo on the deformables in space:
the rendered RGB-D servo with the largest-sample bound of its termination at the rendered
sensor's (4 px) and at the projected sensor's (2 px)."""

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
#: The termination's largest-sample bounds (px) the rendered servo is run with: the
#: sensor's own (None: Rendered.max_sample_error_px) and the projected sensor's.
SERVO_BOUNDS = (None, 2.0)


def camera_errors(output: Path, quick: bool, progress: bool) -> dict:
    """``vision_resolution`` of the rendered camera on every scene of ``CAMERA_SCENES``;
    the rendered RGB-D servo (adaptive) on the deformables in space over spatial_targets'
    targets, with each largest-sample bound of ``SERVO_BOUNDS``."""
    del output
    poses = 1 if quick else VISION_POSES
    scenes = CAMERA_SCENES[:1] if quick else CAMERA_SCENES
    numbers = {"poses": poses, "reach": list(VISION_REACH), "scenes": {
        f"{scene}/{robot or 'default'}/{contour}": vision_resolution(
            "rendered", poses, scene=scene, contour=contour, robot=robot)
        for scene, robot, contour in tqdm(scenes, desc="camera_errors", disable=not progress)},
        "servo": {}}
    cells = [(scene, bound) for scene in SPATIAL_SCENES for bound in SERVO_BOUNDS]
    for scene, bound in tqdm(cells[:1] if quick else cells, desc="camera_errors servo",
                             disable=not progress):
        share, reach = SPATIAL_SCENES[scene]
        offsets = spatial_offsets(default_scenario(scene), 1 if quick else round(20 * share),
                                  bounds=reach)
        settings = () if bound is None else (f"servo.max_sample_error_px={bound}",)
        scenario = default_scenario(
            scene, "servo.contour=rgbd", "servo.step_policy=adaptive", *settings,
            f"max_iterations={40 if quick else MAX_ITERATIONS['rendered']}", sensor="rendered")
        cell = spatial_cell(scenario, offsets)
        numbers["servo"][f"{scene}/{bound}"] = {
            "scene": scene, "bound_px": scenario.sample_error_bound(), **cell,
            "mm_per_px": _mm_per_px(cell["rows"])}
    return numbers


def _mm_per_px(rows: list[dict]) -> float | None:
    """The median over runs of the true shape error (max, mm) per px of the final largest
    sample error: how much shape a pixel of the camera's worst sample is worth."""
    ratios = [row["final_shape_error_mm"]["max"] / row["final_max_sample_error_px"]
              for row in rows if row.get("final_shape_error_mm") is not None
              and row.get("final_max_sample_error_px")]
    return float(np.median(ratios)) if ratios else None


def render_camera_errors(numbers: dict) -> list[tuple[str, str]]:
    rows = [[figures["scene"], figures["robot"], figures["contour"],
             f"{figures['median_error_px']:.3f}", f"{figures['median_largest_error_px']:.2f}",
             f"{figures['median_change_px']:.3f}", f"{figures['p90_change_px']:.3f}",
             f"{figures['median_largest_change_px']:.2f}",
             count_fmt(figures["median_depth_error_mm"], 1),
             count_fmt(figures["median_depth_change_mm"], 1)]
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
                  "the depths (RGB-D): RMS over the samples, median over the poses."),
        ("table", table(["scene", "robot", "contour", "error ASE px", "error largest px",
                         "change ASE px", "change p90 px", "change largest px",
                         "depth error mm", "depth change mm"], rows)),
        ("servo_setup", "The rendered RGB-D servo (adaptive, the default profile) on the "
                        "deformables in space, over the targets of `spatial_targets`, its "
                        "termination's largest-sample bound at the rendered sensor's own and "
                        "at the projected sensor's; success as there; the true shape error "
                        "of the successes; mm per px: the median over every run of its final "
                        "shape error per px of its final largest sample error."),
        ("servo", table(["scene", "largest-sample bound px", "success", "median its",
                         "median shape error mm", "largest shape error mm", "mm per px"],
                        [[cell["scene"], f"{cell['bound_px']:g}", success_text(cell),
                          count_fmt(cell["median_iterations"]),
                          count_fmt(cell["median_shape_error_mm"], 1),
                          count_fmt(cell["max_shape_error_mm"], 1),
                          count_fmt(cell["mm_per_px"], 1)]
                         for cell in numbers["servo"].values()])),
    ]


EXPERIMENTS = (Experiment("camera_errors", camera_errors, render_camera_errors),)
