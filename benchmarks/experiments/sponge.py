"""The sponge (paper Sect. 6): shape servoing of a deformable closed contour over random
targets, and the paper's two "move and shape" experiments; the paper profile, both
readings of its control normalisation. Beyond the paper: "move and shape" in space."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.common import (
    READINGS,
    Experiment,
    count_fmt,
    default_scenario,
    paper_scenario,
    plot_terminated,
    px,
    run_summary,
    table,
)
from diagrams.overrides import Override
from diagrams.run import run
from diagrams.station import OpenLoop, make_station

SPONGE_SENSORS = ("projected", "rendered")
#: (label, scenario, robot, sensor) of the sponge sweeps.
SPONGE_CELLS = (("gantry, projected", "sponge", "gantry", "projected"),
                ("gantry, rendered", "sponge", "gantry", "rendered"),
                ("arm by a handle, rendered", "sponge_arm", "arm", "rendered"))


def sponge_targets(output: Path, quick: bool, progress: bool, targets: int = 10) -> dict:
    """Seeded random targets (+-2 cm, +-0.2 rad) per robot and sensor, the far end
    clamped; success = the paper's termination with final ASE < 1 px; the cost of an
    iteration against the rigid box's."""
    from benchmarks.target_sweep import run_sweep, summarize, sweep_offsets

    del output
    count = 1 if quick else targets
    offsets = sweep_offsets(count, 2026, 0.02, 0.2)
    box_run = run(paper_scenario("box", "max_iterations=60"), 0, (0.05, 0.03, 0.2))
    numbers = {"targets": count, "cells": {},
               "box_iteration_ms": 1e3 * box_run["servo_wall_time_s"] / len(box_run["ase"])}
    cells = [(cell, control) for cell in (SPONGE_CELLS[:1] if quick else SPONGE_CELLS)
             for control in READINGS]
    for (label, name, robot, sensor), control in tqdm(cells, desc="sponge_targets",
                                                      disable=not progress):
        settings = ("max_iterations=40",) if quick else ()
        scenario = paper_scenario(name, *settings, control=control, robot=robot, sensor=sensor,
                                  method="pca-inverse")
        rows = run_sweep(scenario, offsets)
        converged = [row for row in rows if row["converged"]]
        numbers["cells"][f"{label}/{control}"] = {
            "cell": label, "control": control, **summarize(rows), "rows": rows,
            "iteration_ms": float(np.median([1e3 * row["servo_wall_time_s"] /
                                             max(row["frames"], 1) for row in rows])),
            "stalled_below_1px": sum(row["status"] == "stalled" and row["final_ase"] < 1.0
                                     for row in rows),
            "median_final_ase": float(np.median([row["final_ase"] for row in rows])),
            "median_pose_error_mm": float(np.median([
                1e3 * np.hypot(*row["final_pose_error"][:2]) for row in converged]))
            if converged else float("nan")}
    return numbers


def render_sponge_targets(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["cell"], cell["control"],
             f"{cell['successes']}/{cell['runs']} ({cell['stalled_below_1px']} stalled below "
             "1 px)", count_fmt(cell["median_iterations"]), count_fmt(cell["p90_iterations"]),
             count_fmt(cell["median_final_ase"], 2), count_fmt(cell["median_pose_error_mm"], 1),
             count_fmt(cell.get("median_shape_error_mm"), 1),
             count_fmt(cell.get("max_shape_error_mm"), 1),
             count_fmt(cell["iteration_ms"])] for cell in numbers["cells"].values()]
    return [
        ("title", "## The sponge: shape servoing (paper Sect. 6)"),
        ("setup", f"{numbers['targets']} seeded targets per cell (+-2 cm, +-0.2 rad), the far "
                  "end clamped, the paper profile (alpha 0.01); the arm holds the sponge by a "
                  "handle (`sponge_arm`). Success: the paper's termination, met with the robot "
                  "at its command, with final ASE < 1 px. Pose error: the gripper's distance "
                  "from the target pose (the clamp fixes the rest); shape error: the largest "
                  "3-D distance of a top-face vertex from where it was at the target, over "
                  "the successful runs. One servo iteration of the "
                  "rigid box (gantry, projected) "
                  f"costs {numbers['box_iteration_ms']:.1f} ms here."),
        ("table", table(["robot, sensor", "control", "success", "median its", "p90 its",
                         "median final ASE px", "median pose error mm", "median shape error mm",
                         "largest shape error mm", "ms / iteration"],
                        rows))]


def contact_deformation(scenario, final_pose, contour) -> float:
    """Max distance (px) between ``contour`` and the contour the sponge would have at
    ``final_pose`` in free space (the contact arm removed): > 2 px means the contact
    shaped it."""
    free = scenario.with_overrides([Override.set("contact_arm=null")])
    loop = OpenLoop(make_station(free))
    loop.move_to(final_pose, scenario.settle_time)
    return float(np.max(np.linalg.norm((loop.read("contour") - contour).reshape(-1, 2),
                                       axis=1)))


def move_and_shape(output: Path, quick: bool, progress: bool) -> dict:
    """The paper's "move and shape" (its two rows): the sponge, free but for the gripper,
    moved into contact with a second, fixed arm and shaped against it; both sensors."""
    runs, numbers = {}, {"runs": {}}
    cases = [(f"move_and_shape_{n}", sensor, control) for n in (1, 2)
             for sensor in SPONGE_SENSORS for control in READINGS]
    for name, sensor, control in tqdm(cases[:1] if quick else cases, desc="move_and_shape",
                                      disable=not progress):
        settings = ("max_iterations=20",) if quick else ()
        scenario = paper_scenario(name, *settings, control=control, sensor=sensor)
        result = run(scenario, 0, log_contours=True)
        end = result["iterations"]
        contact = contact_deformation(scenario, np.asarray(result["pose"][end]),
                                      np.asarray(result["contour"][end]))
        label = f"{name}, {sensor}, {control}"
        if control == READINGS[0]:
            runs[f"{name}, {sensor}"] = result
        numbers["runs"][label] = {"scenario": name, "sensor": sensor, "control": control,
                                  **run_summary(result), "contact_deformation_px": contact}
    plot_terminated(runs, output / "move_and_shape.png")
    return numbers


def render_move_and_shape(numbers: dict) -> list[tuple[str, str]]:
    rows = [[run["scenario"], run["sensor"], run["control"], run["status"], run["iterations"],
             px(run["initial_ase"], 2), px(run["final_ase"]),
             f"{run['contact_deformation_px']:.1f} "
             f"({'contact' if run['contact_deformation_px'] > 2.0 else 'no contact'})",
             count_fmt((run.get("final_shape_error_mm") or {}).get("max"), 1)]
            for run in numbers["runs"].values()]
    return [
        ("title", "## Move and shape (paper Sect. 6, two rows)"),
        ("setup", "The sponge held at one end by the gantry, otherwise free; a second KUKA LWR "
                  "IV fixed in the workspace (joints locked), its tool a post on the table. The "
                  "target contour is recorded after pressing the sponge into the post; the "
                  "servo starts in free space; the paper profile. Contact: the final contour's "
                  "largest distance from the contour of the sponge at the same gripper pose "
                  "without the post. Shape error: the largest 3-D distance of a top-face "
                  "vertex at the end from where it was when the target was recorded."),
        ("table", table(["scenario", "sensor", "control", "status", "iterations", "ASE_0",
                         "final ASE", "contact deformation px", "shape error mm"], rows)),
        ("figure", f"![ASE](move_and_shape.png) ({READINGS[0]} control)")]


def move_and_shape_3d(output: Path, quick: bool, progress: bool) -> dict:
    """"Move and shape" in space (``move_and_shape_3d``): the sponge lifted into the
    locked arm's tool (contact from above), its default target, each sensor and contour
    kind, our default profile; the contact's own mark on the target: the largest distance
    of a top-face vertex at the target pose with the tool from where it is without it."""
    from diagrams.station import record_target
    from systems.object_points import shape_error

    del output
    cases = [(sensor, contour) for sensor in SPONGE_SENSORS for contour in ("2d", "rgbd")]
    numbers = {"runs": {}}
    for sensor, contour in tqdm(cases[:1] if quick else cases, desc="move_and_shape_3d",
                                disable=not progress):
        scenario = default_scenario("move_and_shape_3d", f"servo.contour={contour}",
                                    *(("max_iterations=20",) if quick else ()), sensor=sensor)
        result = run(scenario, 0)
        numbers["runs"][f"{sensor}/{contour}"] = {
            "sensor": sensor, "contour": contour, **run_summary(result),
            "final_max_sample_error_px": result["final_max_sample_error_px"],
            "final_shape_error_mm": result["final_shape_error_mm"]}
    scenario = default_scenario("move_and_shape_3d")
    pose = scenario.target_pose(scenario.target_offset)
    pressed = record_target(scenario, pose).object_points
    scenario.contact_arm = None
    numbers["contact_deformation_mm"] = shape_error(
        pressed, record_target(scenario, pose).object_points)["max"]
    return numbers


def render_move_and_shape_3d(numbers: dict) -> list[tuple[str, str]]:
    def shape(run):
        error = run["final_shape_error_mm"]
        return "-" if error is None else f"{error['max']:.1f}"

    rows = [[run["sensor"], run["contour"], run["status"], run["iterations"],
             px(run["initial_ase"], 2), px(run["final_ase"]),
             count_fmt(run["final_max_sample_error_px"], 2), shape(run)]
            for run in numbers["runs"].values()]
    return [
        ("title", "## Move and shape in space (beyond the paper)"),
        ("setup", "`move_and_shape_3d`: the sponge of `sponge_6dof`, free but for the arm's "
                  "grip, lifted 3 cm into the tool of a second, locked LWR IV pointing down "
                  "from above its far end (the target contour is recorded there, the tool "
                  "denting and bending the sponge: its top face "
                  f"{numbers['contact_deformation_mm']:.1f} mm from where it is at the same "
                  "pose without the tool); the servo starts in free space; our default "
                  "profile, the 6-DoF servo. The measure of success is the true shape "
                  "error: the largest distance of a top-face vertex from where it was at the "
                  "target."),
        ("table", table(["sensor", "contour", "status", "iterations", "ASE_0", "final ASE",
                         "largest sample px", "shape error mm"], rows))]


EXPERIMENTS = (
    Experiment("sponge_targets", sponge_targets, render_sponge_targets),
    Experiment("move_and_shape", move_and_shape, render_move_and_shape),
    Experiment("move_and_shape_3d", move_and_shape_3d, render_move_and_shape_3d),
)
