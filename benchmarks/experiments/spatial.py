"""Beyond the plane: the 6-DoF servo on ``plate_6dof`` over seeded spatial targets, with
the 2-D and the RGB-D contour, both step policies and both sensors (``spatial_targets``);
what the window M, Tikhonov's lambda and the estimator's poses do with six DoF
(``spatial_variants``); how much the contour says about each axis and how finely the
rendered camera can tell poses apart (``spatial_resolution``); what the depth weight does,
on both sensors (``depth_weights``)."""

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

#: The targets: up to 5 cm per translation axis, 0.3 rad per rotation axis (issue 20).
MAX_TRANSLATION, MAX_ROTATION = 0.05, 0.3
#: spatial_targets' deformables in space: scene -> (its share of the plate's targets, the
#: targets' bounds: m per translation axis, rad per rotation axis). The sponge's far end
#: is clamped 14 cm from the gripper: 1.5 cm and 0.2 rad already stretch and twist it.
SPATIAL_SCENES = {"cable_3d": (1.0, (0.05, 0.3)), "sponge_6dof": (0.5, (0.015, 0.2))}
#: The plate's lowest point must stay this far above the table at a target (m).
TABLE_CLEARANCE = 0.005
CONTOURS = ("2d", "rgbd")
POLICIES = ("constant", "adaptive")
SENSORS = ("projected", "rendered")
#: Iterations a run may take: the constant alpha needs many (capped), the rendered
#: camera costs more per iteration.
MAX_ITERATIONS = {"projected": 1500, "rendered": 600}
#: (label, settings over plate_6dof with the RGB-D contour) of spatial_variants.
VARIANTS = (
    ("M = 8, lambda = 0.01 (plate_6dof)", ()),
    ("M = 5 (the paper's), lambda = 0", ("servo.window_size=5", "servo.num_features=5",
                                         "servo.tikhonov=0")),
    ("M = 5, lambda = 0.01", ("servo.window_size=5", "servo.num_features=5")),
    ("M = 6", ("servo.window_size=6",)),
    ("M = 12", ("servo.window_size=12",)),
    ("lambda = 0", ("servo.tikhonov=0",)),
    ("lambda = 0.1", ("servo.tikhonov=0.1",)),
    ("lambda = 1", ("servo.tikhonov=1",)),
    ("commanded poses (the paper's r + dr)", ("estimator_pose=commanded",)),
    ("commanded poses, 2-D contour", ("estimator_pose=commanded", "servo.contour=2d")),
    ("2-D contour", ("servo.contour=2d",)),
)
#: Finite-difference steps of the contour sensitivity: 1 mm, 10 mrad.
SENSITIVITY_STEPS = (1e-3, 1e-2)
#: The poses: this many drawn within 2 mm per translation axis and 10 mrad per rotation
#: axis of the target, at each the extraction's error against the exact projection.
VISION_POSES, VISION_REACH = 12, (2e-3, 1e-2)
#: spatial_resolution's finer camera: twice the pixels per side, the same field of view.
FINE_CAMERA = ("camera.width=1280", "camera.height=960")
#: servo.depth_weight values (px per m) of depth_weights; plate_6dof's default among them.
DEPTH_WEIGHTS = (100.0, 250.0, 500.0, 1000.0, 2000.0)
#: depth_weights' targets: drawn as spatial_targets' but from another seed, so that a
#: default chosen on them is judged by spatial_targets on targets it was not chosen on.
VALIDATION_SEED = 7


def spatial_offsets(scenario, count: int, seed: int = 2026,
                    bounds=(MAX_TRANSLATION, MAX_ROTATION)) -> np.ndarray:
    """``count`` seeded target offsets (dx, dy, dz, droll, dpitch, dyaw), uniform within
    ``bounds`` (m per translation axis, rad per rotation axis), keeping those inside the
    workspace whose object stays above the table (drawn in order: the first ``count``
    that do)."""
    from benchmarks.target_sweep import sweep_offsets

    candidates = sweep_offsets(20 * count, seed, *bounds, 6)
    kept = []
    for offset in candidates:
        pose = scenario.target_pose(offset)
        if scenario.workspace_contains(pose) and \
                scenario.table_clearance(pose) >= TABLE_CLEARANCE:
            kept.append(offset)
        if len(kept) == count:
            return np.array(kept)
    raise ValueError(f"only {len(kept)} of {len(candidates)} spatial targets are reachable")


def spatial_cell(scenario, offsets) -> dict:
    """A sweep's figures (``target_sweep.summarize``), the stalls, and the successful
    runs' median absolute pose error per axis (mm, mrad) and p90 of the position error."""
    from benchmarks.target_sweep import run_sweep, status_counts, successful, summarize

    rows = run_sweep(scenario, offsets)
    good = successful(rows)
    errors = np.abs(np.array([row["final_pose_error"] for row in good])).reshape(-1, 6)
    position = np.linalg.norm(errors[:, :3], axis=1)
    return {**summarize(rows), "rows": rows,
            "stalls": sum(row["status"] == "stalled" for row in rows),
            "statuses": status_counts(rows),
            "median_error_per_axis": (np.median(errors, axis=0) * 1e3).tolist()
            if good else [float("nan")] * 6,
            "median_position_error_mm": float(np.median(position) * 1e3) if good
            else float("nan"),
            "p90_position_error_mm": float(np.percentile(position, 90) * 1e3) if good
            else float("nan"),
            "median_rotation_error_mrad": float(np.median(np.linalg.norm(
                errors[:, 3:], axis=1)) * 1e3) if good else float("nan")}


def _scene_cells(scene: str, offsets, quick: bool, progress: bool) -> dict:
    """``scene`` over ``offsets``: {2-D, RGB-D contour} x {constant alpha, adaptive} x
    {projected, rendered} (the first cell alone when ``quick``)."""
    cells = [(sensor, contour, policy) for sensor in SENSORS for contour in CONTOURS
             for policy in POLICIES]
    numbers = {}
    for sensor, contour, policy in tqdm(cells[:1] if quick else cells,
                                        desc=f"spatial_targets {scene}", disable=not progress):
        cap = 40 if quick else MAX_ITERATIONS[sensor]
        scenario = default_scenario(scene, f"servo.contour={contour}",
                                    f"servo.step_policy={policy}", f"max_iterations={cap}",
                                    sensor=sensor)
        numbers[f"{sensor}/{contour}/{policy}"] = {
            "sensor": sensor, "contour": contour, "policy": policy,
            "gain": scenario.servo.gain, "max_iterations": cap,
            **spatial_cell(scenario, offsets)}
    return numbers


def spatial_targets(output: Path, quick: bool, progress: bool, targets: int = 20) -> dict:
    """plate_6dof over seeded spatial targets, and the deformables in space
    (``SPATIAL_SCENES``: their share of the targets, within their bounds): {2-D, RGB-D
    contour} x {constant alpha, adaptive} x {projected, rendered} each."""
    del output
    count = 1 if quick else targets
    offsets = spatial_offsets(default_scenario("plate_6dof"), count)
    numbers = {"targets": count, "offsets": offsets.tolist(),
               "cells": _scene_cells("plate_6dof", offsets, quick, progress), "scenes": {}}
    for scene, (share, bounds) in SPATIAL_SCENES.items():
        scene_count = 1 if quick else round(share * targets)
        scene_offsets = spatial_offsets(default_scenario(scene), scene_count, bounds=bounds)
        numbers["scenes"][scene] = {
            "targets": scene_count, "bounds": list(bounds), "offsets": scene_offsets.tolist(),
            "cells": _scene_cells(scene, scene_offsets, quick, progress)}
    return numbers


def contour_sensitivity(scenario) -> dict:
    """How much the contour says about each axis at the scenario's target: the ASE that a
    1 mm move along x, y, z and a 10 mrad turn about x, y, z cause (per mm and per mrad),
    from the station moved there and settled; and the smallest singular value of that
    2K x 6 (or 3K x 6) Jacobian in the same units and its direction (a unit vector over
    mm along x, y, z and mrad about x, y, z: the motion the contour shows least)."""
    from diagrams.station import OpenLoop, make_station

    space, K = scenario.servo.pose_space, scenario.servo.num_samples
    target = scenario.target_pose(scenario.target_offset)
    loop = OpenLoop(make_station(scenario, tracking=False))
    loop.move_to(target, scenario.settle_time)
    reference = loop.read("contour")
    columns = []
    for axis in range(6):
        step = SENSITIVITY_STEPS[axis // 3]
        loop.move_to(space.step(target, np.eye(6)[axis] * step), scenario.settle_time)
        per_unit = 1e3 * step  # mm or mrad
        columns.append((loop.read("contour") - reference) / per_unit)
    jacobian = np.column_stack(columns) / (2 * K)  # ASE-sized: ||dc|| / 2K per mm | mrad
    _, singular_values, directions = np.linalg.svd(jacobian, full_matrices=False)
    # Each direction's sign: its largest part positive (an SVD's signs are arbitrary).
    directions *= np.sign(directions[np.arange(6), np.abs(directions).argmax(axis=1)])[:, None]
    return {"per_axis": np.linalg.norm(jacobian, axis=0).tolist(),
            "singular_values": singular_values.tolist(), "directions": directions.tolist()}


def vision_resolution(sensor: str, poses: int = VISION_POSES, seed: int = 0,
                      settings=(), scene: str = "plate_6dof", contour: str = "rgbd",
                      robot: str | None = None, sensor_settings=()) -> dict:
    """How finely a camera (``sensor`` on ``scene``, its ``robot``, with ``contour``)
    tells poses apart near the target: at the target and at ``poses`` seeded poses within
    ``VISION_REACH`` of it, its contour's error against the projected sensor's at the same
    pose (the exact projection and the exact depths), e(r) = c(r) - c_exact(r). The servo
    sees e(r) - e(r*) as motion (the target is recorded by the same camera), so its size is
    the smallest change the camera can be trusted with: median and p90 of its ASE (px, on
    u, v), the median over poses of its largest sample (px) and median RMS depth change
    (mm, RGB-D); and the error itself (ASE px, largest sample px, RMS depth mm), and the
    depths' RMS error against the object's true surface along the camera's own sample
    rays (``surface_depths``: where the sample is, not where the projection's is; None for
    a sponge, whose silhouette is not its top face).
    ``settings``: overrides of the scene for both (e.g. another camera);
    ``sensor_settings``: for the camera's alone (e.g. ``sensor.edges=subpixel``)."""
    from diagrams.station import OpenLoop, make_station

    kinds = {} if robot is None else {"robot": robot}
    scenarios = [default_scenario(scene, f"servo.contour={contour}", *settings, *own,
                                  sensor=kind, **kinds)
                 for kind, own in ((sensor, sensor_settings), ("projected", ()))]
    scenario = scenarios[0]
    space, K = scenario.servo.pose_space, scenario.servo.num_samples
    weight = scenario.servo.depth_weight
    target = scenario.target_pose(scenario.target_offset)
    loops = [OpenLoop(make_station(kind, tracking=False)) for kind in scenarios]
    rng = np.random.default_rng(seed)
    reach = space.amplitudes(*VISION_REACH)
    errors, surface_errors = [], []
    for pose in [target, *(space.step(target, rng.uniform(-1, 1, space.dimension) * reach)
                           for _ in range(poses))]:
        for loop in loops:
            loop.move_to(pose, scenario.settle_time)
        seen, exact = (loop.read("contour") for loop in loops)
        errors.append(seen - exact)
        if contour == "rgbd":
            surface = surface_depths(scenario.object, loops[1].station.camera,
                                     seen[:2 * K].reshape(K, 2), loops[1].read("object_points"))
            if surface is not None:
                surface_errors.append(seen[2 * K:] / weight - surface)
    errors = np.array(errors)
    changes = errors[1:] - errors[0]
    uv = slice(0, 2 * K)

    def ase(rows):
        return np.linalg.norm(rows[:, uv], axis=1) / (2 * K)

    def largest(rows):  # the largest sample's (u, v) distance, per pose
        return np.linalg.norm(rows[:, uv].reshape(len(rows), K, 2), axis=2).max(axis=1)

    figures = {"poses": poses, "reach": list(VISION_REACH), "sensor": sensor, "scene": scene,
               "robot": type(scenario.robot).__name__.lower(), "contour": contour, "num_samples": K,
               "median_change_px": float(np.median(ase(changes))),
               "p90_change_px": float(np.percentile(ase(changes), 90)),
               "median_largest_change_px": float(np.median(largest(changes))),
               "median_error_px": float(np.median(ase(errors))),
               "median_largest_error_px": float(np.median(largest(errors))),
               "median_depth_change_mm": None, "median_depth_error_mm": None}
    if contour == "rgbd":
        def rms_mm(rows):
            return 1e3 * np.linalg.norm(rows[:, 2 * K:], axis=1) / np.sqrt(K) / weight

        figures["median_depth_change_mm"] = float(np.median(rms_mm(changes)))
        figures["median_depth_error_mm"] = float(np.median(rms_mm(errors)))
    figures["median_surface_depth_error_mm"] = float(np.median(
        1e3 * np.linalg.norm(surface_errors, axis=1) / np.sqrt(K))) if surface_errors else None
    return figures


def surface_depths(held, camera, uv: np.ndarray, points: np.ndarray) -> np.ndarray | None:
    """The depth (m) of the held object's visible surface along each pixel's ray: a plate's
    top face (the plane of its shape points), a cable's front (its centre line's depth
    less the radius along the ray); None for another kind (a sponge's silhouette is not
    its top face) or a ray that misses."""
    from diagrams.cable import ChainCable
    from diagrams.objects import Box, LPlate
    from systems.contour_depth import curve_depths, plane_depths

    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if isinstance(held, (Box, LPlate)):
        normal = np.cross(points[1] - points[0], points[2] - points[0])
        return plane_depths(camera, uv, points[0], normal)
    if isinstance(held, ChainCable):
        centre = curve_depths(camera, uv, points)
        rays = np.column_stack([(uv[:, 0] - camera.cx) / camera.fx,
                                (uv[:, 1] - camera.cy) / camera.fy, np.ones(len(uv))])
        return None if centre is None else centre - held.radius / np.linalg.norm(rays, axis=1)
    return None


def spatial_variants(output: Path, quick: bool, progress: bool, targets: int = 20) -> dict:
    """The RGB-D contour, adaptive, projected, over spatial_targets' targets: the window M,
    Tikhonov's lambda, the commanded poses, the 2-D contour."""
    del output
    count = 1 if quick else targets
    offsets = spatial_offsets(default_scenario("plate_6dof"), count)
    cap = 40 if quick else MAX_ITERATIONS["projected"]
    numbers = {"targets": count, "variants": {}}
    for label, settings in tqdm(VARIANTS[:1] if quick else VARIANTS, desc="spatial_variants",
                                disable=not progress):
        scenario = default_scenario("plate_6dof", "servo.contour=rgbd", *settings,
                                    f"max_iterations={cap}")
        numbers["variants"][label] = {"variant": label, **spatial_cell(scenario, offsets)}
    return numbers


def spatial_resolution(output: Path, quick: bool, progress: bool, targets: int = 20) -> dict:
    """How much each contour says about each axis at plate_6dof's target, how finely the
    rendered camera tells poses apart there; and the same, and the rendered RGB-D servo
    over spatial_targets' targets, with a camera of twice the pixels per side."""
    del output, progress
    poses = 2 if quick else VISION_POSES
    count = 1 if quick else targets
    fine = default_scenario("plate_6dof", "servo.contour=rgbd", *FINE_CAMERA,
                            f"max_iterations={40 if quick else MAX_ITERATIONS['rendered']}",
                            sensor="rendered")
    return {"sensitivity": {contour: contour_sensitivity(default_scenario(
                "plate_6dof", f"servo.contour={contour}")) for contour in CONTOURS},
            "vision": vision_resolution("rendered", poses),
            "fine": {"camera": f"{fine.camera.width} x {fine.camera.height}",
                     "sensitivity": contour_sensitivity(default_scenario(
                         "plate_6dof", *FINE_CAMERA)),
                     "vision": vision_resolution("rendered", poses, settings=FINE_CAMERA),
                     "servo": spatial_cell(fine, spatial_offsets(
                         default_scenario("plate_6dof"), count))}}


def depth_weights(output: Path, quick: bool, progress: bool, targets: int = 20) -> dict:
    """plate_6dof, RGB-D, adaptive, on both sensors, for each depth weight of
    ``DEPTH_WEIGHTS``, over targets drawn as spatial_targets' from ``VALIDATION_SEED``."""
    del output
    count = 1 if quick else targets
    offsets = spatial_offsets(default_scenario("plate_6dof"), count, VALIDATION_SEED)
    cells = [(sensor, weight) for sensor in SENSORS for weight in DEPTH_WEIGHTS]
    numbers = {"targets": count, "seed": VALIDATION_SEED, "offsets": offsets.tolist(),
               "cells": {}}
    for sensor, weight in tqdm(cells[:1] if quick else cells, desc="depth_weights",
                               disable=not progress):
        cap = 40 if quick else MAX_ITERATIONS[sensor]
        scenario = default_scenario("plate_6dof", "servo.contour=rgbd",
                                    f"servo.depth_weight={weight}", f"max_iterations={cap}",
                                    sensor=sensor)
        numbers["cells"][f"{sensor}/{weight:g}"] = {"sensor": sensor, "weight": weight,
                                                   **spatial_cell(scenario, offsets)}
    return numbers


def _cell_columns(cell: dict) -> list:
    """A sweep cell's success, median / p90 iterations, median position and rotation
    errors, stalls: the columns every spatial table shares."""
    return [success_text(cell), count_fmt(cell["median_iterations"]),
            count_fmt(cell["p90_iterations"]), count_fmt(cell["median_position_error_mm"], 1),
            count_fmt(cell["median_rotation_error_mrad"]), cell["stalls"]]


def _errors(cell: dict) -> str:
    mm = "/".join(count_fmt(value, 1) for value in cell["median_error_per_axis"][:3])
    mrad = "/".join(count_fmt(value) for value in cell["median_error_per_axis"][3:])
    return f"{mm} mm, {mrad} mrad"


def spatial_verdict(numbers: dict) -> str:
    """The issue's goal judged on the numbers: projected, adaptive, RGB-D at least 18/20
    converged with median pose errors <= 5 mm and <= 30 mrad; rendered within a factor 2
    of that error, read both ways (of the goal's bounds, and of the projected cell's
    measured errors), and its success count against the same 18/20."""
    cells = numbers["cells"]
    goal, rendered = cells.get("projected/rgbd/adaptive"), cells.get("rendered/rgbd/adaptive")
    if goal is None:
        return "The goal's cell (projected, RGB-D, adaptive) was not measured."
    runs = numbers["targets"]
    keys = ("median_position_error_mm", "median_rotation_error_mrad")
    bounds = (5.0, 30.0)
    met = goal["successes"] >= 0.9 * runs and all(
        goal[key] <= bound for key, bound in zip(keys, bounds, strict=True))
    text = (f"Goal (projected, adaptive, RGB-D: >= {0.9 * runs:.0f}/{runs} converged, median "
            f"errors <= 5 mm and <= 30 mrad): {'met' if met else 'NOT met'} "
            f"({goal['successes']}/{goal['runs']}, {count_fmt(goal['median_position_error_mm'], 1)}"
            f" mm, {count_fmt(goal['median_rotation_error_mrad'])} mrad).")
    if rendered is None:
        return text

    def within(references) -> str:
        inside = all(rendered[key] <= 2.0 * reference
                     for key, reference in zip(keys, references, strict=True))
        return (f"{'yes' if inside else 'no'} (<= {count_fmt(2 * references[0], 1)} mm and "
                f"<= {count_fmt(2 * references[1], 1)} mrad)")

    converged = rendered["successes"] >= 0.9 * runs
    return text + (
        f" Rendered (RGB-D, adaptive: {rendered['successes']}/{rendered['runs']}, "
        f"{count_fmt(rendered['median_position_error_mm'], 1)} mm, "
        f"{count_fmt(rendered['median_rotation_error_mrad'])} mrad): within a factor 2 of the "
        f"goal's bounds: {within(bounds)}; within a factor 2 of the projected cell's errors: "
        f"{within([goal[key] for key in keys])}; >= {0.9 * runs:.0f}/{runs} converged: "
        f"{'yes' if converged else 'no'}.")


def render_spatial_targets(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["sensor"], cell["contour"], f"{cell['policy']} (alpha {cell['gain']:g})",
             *_cell_columns(cell)[:5], _errors(cell), cell["stalls"]]
            for cell in numbers["cells"].values()]
    return [
        ("title", "## Spatial targets: the 6-DoF servo on `plate_6dof` (beyond the paper)"),
        ("setup", f"{numbers['targets']} seeded targets (up to 5 cm per translation axis, "
                  "0.3 rad per rotation axis; drawn in order, those outside the workspace or "
                  "putting the plate into the table skipped), the default profile, M = 8, "
                  "k = 6, the ASE threshold 0.1 px. Success: converged (final ASE < 0.1 px, "
                  "so < 1 px, every sample within the sensor's bound, the arm at its command); "
                  "iterations and pose errors of the successful runs (position: "
                  "the norm; rotation: the angle left; per axis: median |error| in x / y / z, "
                  "then about x / y / z). Runs capped at "
                  f"{MAX_ITERATIONS['projected']} (projected) and "
                  f"{MAX_ITERATIONS['rendered']} (rendered) iterations."),
        ("table", table(["sensor", "contour", "step policy", "success", "median its",
                         "p90 its", "median position error mm", "median rotation error mrad",
                         "median error per axis", "stalls"], rows)),
        ("verdict", spatial_verdict(numbers)),
        *(_scenes_parts(numbers["scenes"]) if numbers.get("scenes") else []),
    ]


#: The deformables' goals (issue 26): converged of their targets, median shape error (mm).
SCENE_GOALS = {"cable_3d": (16 / 20, 5.0), "sponge_6dof": (8 / 10, 5.0)}


def _scenes_parts(scenes: dict) -> list[tuple[str, str]]:
    """The deformables' table (the true shape error: the largest distance of one of the
    object's points from where it was at the target) and the goals judged."""
    rows = [[scene, cell["sensor"], cell["contour"], f"{cell['policy']} (alpha {cell['gain']:g})",
             success_text(cell), count_fmt(cell["median_iterations"]),
             count_fmt(cell["p90_iterations"]), count_fmt(cell["median_shape_error_mm"], 1),
             count_fmt(cell["max_shape_error_mm"], 1), cell["stalls"]]
            for scene, numbers in scenes.items() for cell in numbers["cells"].values()]
    counts = ", ".join(
        f"`{scene}` {numbers['targets']} (up to {1e3 * numbers['bounds'][0]:g} mm per "
        f"translation axis, {numbers['bounds'][1]:g} rad per rotation axis)"
        for scene, numbers in scenes.items())
    return [
        ("scenes_setup", "The deformables in space, over seeded targets drawn as the plate's: "
                         f"{counts}; the same cells, caps and success. Their measure of "
                         "success is the true shape error (the largest 3-D distance of one of "
                         "the object's points, the cable's nodes or every vertex of the "
                         "sponge's top face, from where it was when the target was "
                         "recorded), median and largest over the successful runs."),
        ("scenes_table", table(["scene", "sensor", "contour", "step policy", "success",
                                "median its", "p90 its", "median shape error mm",
                                "largest shape error mm", "stalls"], rows)),
        ("scenes_verdict", " ".join(_scene_verdict(scene, numbers)
                                    for scene, numbers in scenes.items())),
    ]


def _scene_verdict(scene: str, numbers: dict) -> str:
    """A deformable's goal (projected, adaptive, RGB-D: converged share and median shape
    error) and the rendered cell against a factor 2 of the projected shape error."""
    share, bound = SCENE_GOALS.get(scene, (0.9, 5.0))
    runs, cells = numbers["targets"], numbers["cells"]
    goal, rendered = cells.get("projected/rgbd/adaptive"), cells.get("rendered/rgbd/adaptive")
    if goal is None:
        return f"`{scene}`: the goal's cell (projected, RGB-D, adaptive) was not measured."
    shape = goal["median_shape_error_mm"]
    met = goal["successes"] >= share * runs and shape is not None and shape <= bound
    text = (f"`{scene}` goal (projected, adaptive, RGB-D: >= {share * runs:.0f}/{runs} "
            f"converged, median shape error <= {bound:g} mm): {'met' if met else 'NOT met'} "
            f"({goal['successes']}/{goal['runs']}, {count_fmt(shape, 1)} mm).")
    if rendered is None or shape is None:
        return text
    seen = rendered["median_shape_error_mm"]
    inside = seen is not None and seen <= 2.0 * shape
    return text + (f" Rendered (RGB-D, adaptive: {rendered['successes']}/{rendered['runs']}, "
                   f"{count_fmt(seen, 1)} mm): within a factor 2 of the projected shape error: "
                   f"{'yes' if inside else 'no'}.")


AXES = ("x", "y", "z", "about x", "about y", "about z")


def _direction(vector) -> str:
    """The main parts of a unit vector over (mm along x, y, z; mrad about x, y, z)."""
    parts = sorted(range(6), key=lambda axis: -abs(vector[axis]))
    return ", ".join(f"{vector[axis]:+.2f} {AXES[axis]}" for axis in parts
                     if abs(vector[axis]) >= 0.3)


def vision_text(numbers: dict) -> str:
    """The rendered camera's pose resolution (``vision_resolution``) in poses, through the
    2-D contour's sensitivity: per axis alone and along each singular direction."""
    from diagrams.servo import ServoConfig

    vision, sensitivity = numbers["vision"], numbers["sensitivity"]["2d"]
    weight = ServoConfig().depth_weight
    change, per_axis = vision["median_change_px"], sensitivity["per_axis"]
    mm = "/".join(f"{change / value:.1f}" for value in per_axis[:3])
    mrad = "/".join(f"{change / value:.0f}" for value in per_axis[3:])
    reach_mm, reach_mrad = (1e3 * value for value in vision["reach"])
    spectrum = "; ".join(
        f"{change / value:.0f} ({_direction(direction)})" for value, direction in
        reversed(list(zip(sensitivity["singular_values"], sensitivity["directions"],
                          strict=True))) if change / value >= 2.0)
    return (f"The rendered camera near plate_6dof's target ({vision['poses']} poses within "
            f"{reach_mm:g} mm and {reach_mrad:g} mrad per axis): its extracted contour is off "
            f"the exact projection by an ASE of {vision['median_error_px']:.3f} px (median), "
            f"and that error changes from the target's by {change:.3f} px (median; p90 "
            f"{vision['p90_change_px']:.3f} px), which the servo cannot tell from motion (the "
            "target is recorded by the same camera). By the 2-D contour's sensitivity that is "
            f"as much as a move of {mm} mm along x/y/z alone or a turn of {mrad} mrad about "
            f"x/y/z alone, and along the Jacobian's weak directions, weakest first, as much as "
            f"(mm and mrad together) {spectrum}: moves and turns that the 2-D contour shows "
            "alike, and the rendered 2-D servo cannot place the plate finer. Its depths are "
            f"off the plate's by {vision['median_depth_error_mm']:.1f} mm RMS (median), "
            f"changing from the target's by {vision['median_depth_change_mm']:.1f} mm: at the "
            f"default depth weight ({weight:g} px/m) "
            f"{weight * vision['median_depth_change_mm'] / 1e3:.2f} px per sample in the RGB-D "
            f"contour, against {change * np.sqrt(2 * vision['num_samples']):.2f} px per (u, v) "
            "coordinate (the depth part grows with the weight).")


def chosen_weight(numbers: dict) -> float | None:
    """The depth weight depth_weights picks: the most rendered successes, then the lowest
    rendered median position error (the projected sensor converges at every weight; the
    rendered camera is where the weight matters). None without rendered cells."""
    rendered = [cell for cell in numbers["cells"].values() if cell["sensor"] == "rendered"]
    if not rendered:
        return None
    best = max(rendered, key=lambda cell: (cell["successes"], -np.nan_to_num(
        cell["median_position_error_mm"], nan=np.inf)))
    return best["weight"]


def render_depth_weights(numbers: dict) -> list[tuple[str, str]]:
    from diagrams.servo import ServoConfig

    default, chosen = ServoConfig().depth_weight, chosen_weight(numbers)

    def label(weight):
        marks = [name for name, value in (("chosen", chosen), ("default", default))
                 if weight == value]
        return f"{weight:g}" + (f" ({', '.join(marks)})" if marks else "")

    rows = [[cell["sensor"], label(cell["weight"]), *_cell_columns(cell)]
            for cell in numbers["cells"].values()]
    verdict = ("No rendered cells: no weight chosen." if chosen is None else
               f"The rule (the most rendered successes, then the lowest rendered median "
               f"position error) picks {chosen:g} px/m; `servo.depth_weight`'s default is "
               f"{default:g} px/m" + (": the chosen one." if chosen == default else
                                      ": NOT the chosen one."))
    return [
        ("title", "## Depth weights: the RGB-D contour's depth in pixels"),
        ("setup", f"plate_6dof, the RGB-D contour, the adaptive step policy, over "
                  f"{numbers['targets']} targets drawn as those of `spatial_targets` but from "
                  f"another seed ({numbers['seed']}: the default is "
                  "chosen here and judged there, on targets it was not chosen on), for each "
                  "`servo.depth_weight` (px per m of depth); success, iterations and pose "
                  "errors as there."),
        ("table", table(["sensor", "depth weight px/m", "success", "median its", "p90 its",
                         "median position error mm", "median rotation error mrad", "stalls"],
                        rows)),
        ("verdict", verdict),
    ]


def render_spatial_variants(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["variant"], *_cell_columns(cell)] for cell in numbers["variants"].values()]
    return [
        ("title", "## Spatial variants: the window, lambda and the poses with six DoF"),
        ("setup", f"plate_6dof, the projected sensor, the adaptive step policy, the RGB-D "
                  f"contour unless the row says otherwise, over the {numbers['targets']} "
                  "targets of `spatial_targets`; k = min(6, M); success, iterations and pose "
                  "errors as there."),
        ("table", table(["variant", "success", "median its", "p90 its",
                         "median position error mm", "median rotation error mrad", "stalls"],
                        rows)),
    ]


def cameras_text(numbers: dict) -> str:
    """The default camera against the finer one: the pose each tells apart (through its own
    2-D sensitivity), and the rendered RGB-D servo with the finer one."""
    rows = []
    for label, vision, sensitivity in (
            ("640 x 480 (plate_6dof's)", numbers["vision"], numbers["sensitivity"]["2d"]),
            (numbers["fine"]["camera"], numbers["fine"]["vision"],
             numbers["fine"]["sensitivity"])):
        change, per_axis = vision["median_change_px"], sensitivity["per_axis"]
        rows.append([label, f"{vision['median_error_px']:.3f}", f"{change:.3f}",
                     "/".join(f"{change / value:.2f}" for value in per_axis[:3]),
                     "/".join(f"{change / value:.1f}" for value in per_axis[3:]),
                     f"{vision['median_depth_change_mm']:.2f}"])
    servo = numbers["fine"]["servo"]
    return ("A camera of twice the pixels per side (the same field of view): the error of its "
            "contour (px of its own), that error's change near the target, and the pose that "
            "change is worth through its own 2-D sensitivity along each axis alone; then the "
            "rendered RGB-D servo (adaptive) with it over the targets of `spatial_targets`:\n\n" +
            table(["camera", "contour error ASE px", "its change px", "x/y/z mm alone",
                   "about x/y/z mrad alone", "depth change mm"], rows) +
            f"\n\nWith the {numbers['fine']['camera']} camera: {success_text(servo)} converged, "
            f"median {count_fmt(servo['median_iterations'])} iterations, "
            f"{count_fmt(servo['median_position_error_mm'], 1)} mm and "
            f"{count_fmt(servo['median_rotation_error_mrad'])} mrad (the same ASE threshold, "
            "in its own pixels).")


def render_spatial_resolution(numbers: dict) -> list[tuple[str, str]]:
    sensitivity = [[contour, *(f"{value:.4f}" for value in figures["per_axis"]),
                    " / ".join(f"{value:.4f}" for value in figures["singular_values"])]
                   for contour, figures in numbers["sensitivity"].items()]
    return [
        ("title", "## Spatial resolution: what the contour says about each axis"),
        ("sensitivity", "What the contour says about each axis at plate_6dof's target: the "
                        "ASE (px) of a 1 mm move along x, y, z and of a 1 mrad turn about x, "
                        "y, z (from 10 mrad turns), and the singular values of that Jacobian "
                        "in the same units (the last the weakest combined direction):\n\n" +
         table(["contour", "x", "y", "z", "about x", "about y", "about z", "singular values"],
               sensitivity)),
        ("vision", vision_text(numbers)),
        ("cameras", cameras_text(numbers)),
    ]


EXPERIMENTS = (Experiment("spatial_targets", spatial_targets, render_spatial_targets),
               Experiment("spatial_variants", spatial_variants, render_spatial_variants),
               Experiment("spatial_resolution", spatial_resolution, render_spatial_resolution),
               Experiment("depth_weights", depth_weights, render_depth_weights))
