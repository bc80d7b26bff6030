"""Beyond the paper: our default loop (the adaptive step policy, the robust termination,
the frame gate, recoveries) over seeded random targets in every scene, and the step
policies side by side."""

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

#: Target bounds by object: (max translation m, max rotation rad).
BOUNDS = {"plate": (0.08, 0.35), "cable": (0.07, 0.5), "sponge": (0.02, 0.2)}
#: (label, scenario, robot, sensor, bounds) of default_targets.
SCENES = (
    ("box", "box", "gantry", "projected", "plate"),
    ("box", "box", "arm", "projected", "plate"),
    ("L-plate", "l_shape", "gantry", "projected", "plate"),
    ("cable", "cable", "gantry", "projected", "cable"),
    ("cable", "cable", "arm", "projected", "cable"),
    ("box by a handle (`box_arm`)", "box_arm", "arm", "rendered", "plate"),
    ("`box_arm_tilted`, tilted + rolled camera", "box_arm_tilted", "arm", "rendered", "plate"),
    ("cable", "cable", "arm", "rendered", "cable"),
    ("`cable_tilted`, tilted + rolled camera", "cable_tilted", "arm", "rendered", "cable"),
    ("`box_marker`, marker tracking", "box_marker", "arm", "rendered", "plate"),
    ("`cable_marker`, marker tracking", "cable_marker", "arm", "rendered", "cable"),
    ("sponge", "sponge", "gantry", "projected", "sponge"),
    ("sponge by a handle (`sponge_arm`)", "sponge_arm", "arm", "rendered", "sponge"),
)


def sweep_cell(scenario, offsets) -> dict:
    """A sweep of ``scenario`` over target ``offsets``: its rows, ``summarize``'s figures
    and the converged runs' median pose errors (mm, mrad)."""
    from benchmarks.target_sweep import run_sweep, status_counts, successful, summarize

    rows = run_sweep(scenario, offsets)
    good = successful(rows)
    errors = np.array([row["final_pose_error"] for row in good]).reshape(-1, 3)
    return {**summarize(rows), "rows": rows,
            "median_position_error_mm": float(np.median(1e3 * np.hypot(*errors[:, :2].T)))
            if good else float("nan"),
            "median_rotation_error_mrad": float(np.median(1e3 * np.abs(errors[:, 2])))
            if good else float("nan"),
            "statuses": status_counts(rows)}


def default_targets(output: Path, quick: bool, progress: bool, targets: int = 20) -> dict:
    """Our default loop in every scene: seeded random targets per scene (the plates
    +-8 cm, +-0.35 rad; the cable +-7 cm, +-0.5 rad; the sponge +-2 cm, +-0.2 rad)."""
    from benchmarks.target_sweep import sweep_offsets

    del output
    count = 1 if quick else targets
    numbers = {"targets": count, "cells": {}}
    for label, name, robot, sensor, bounds in tqdm(SCENES[:1] if quick else SCENES,
                                                   desc="default_targets", disable=not progress):
        settings = ("max_iterations=60",) if quick else ()
        scenario = default_scenario(name, *settings, robot=robot, sensor=sensor)
        numbers["cells"][f"{name}/{robot}/{sensor}"] = {
            "scene": label, "robot": robot, "sensor": sensor,
            **sweep_cell(scenario, sweep_offsets(count, 2026, *BOUNDS[bounds]))}
    return numbers


def render_default_targets(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["scene"], cell["robot"], cell["sensor"],
             success_text(cell),
             count_fmt(cell["median_iterations"]), count_fmt(cell["p90_iterations"]),
             count_fmt(cell["median_position_error_mm"], 1),
             count_fmt(cell["median_rotation_error_mrad"]),
             count_fmt(cell.get("median_shape_error_mm"), 1),
             count_fmt(cell.get("max_shape_error_mm"), 1),
             count_fmt(cell["median_wall_s"], 1)]
            for cell in numbers["cells"].values()]
    return [
        ("title", "## Our default loop in every scene (beyond the paper)"),
        ("setup", f"{numbers['targets']} seeded targets per scene, the default profile (the "
                  "adaptive step policy from alpha 0.01 or the scenario's, the robust "
                  "termination behind the frame gate, 2 recoveries). Success: converged (the "
                  "ASE rule with every sample within the sensor's bound and the robot at its "
                  "command, still on target at the held pose) with final ASE < 1 px; "
                  "iterations (the M = 5 initialisation included), pose errors and true "
                  "shape errors (the largest 3-D distance of one of the object's points: the "
                  "plate's corners, the cable's nodes, the sponge's top-face vertices, from "
                  "where it was when the target was recorded) of the successful runs."),
        ("table", table(["scene", "robot", "sensor", "success", "median its", "p90 its",
                         "median position error mm", "median rotation error mrad",
                         "median shape error mm", "largest shape error mm",
                         "median wall s"], rows))]


#: (label, scenario, robot, sensor, bounds, targets, settings) of step_policies.
POLICY_CELLS = (
    ("box, projected", "box", "arm", "projected", "plate", 50, ()),
    ("L-plate, projected", "l_shape", "arm", "projected", "plate", 50, ()),
    ("cable, projected", "cable", "arm", "projected", "cable", 50, ()),
    ("`box_arm`, rendered", "box_arm", "arm", "rendered", "plate", 20, ("max_iterations=600",)),
    ("cable, rendered", "cable", "arm", "rendered", "cable", 20, ("max_iterations=600",)),
    ("cable, gantry, projected, the paper's noise sigma = 0.01 L = 2.77 px", "cable", "gantry",
     "projected", "cable", 20, ("contour_noise_px=2.77", "max_iterations=1500")),
)
POLICIES = ("constant", "adaptive")


def step_policies(output: Path, quick: bool, progress: bool) -> dict:
    """The step policies side by side, alpha = 0.01 for both, the default profile
    otherwise."""
    from benchmarks.target_sweep import sweep_offsets

    del output
    numbers = {"cells": {}}
    cells = [(cell, policy) for cell in (POLICY_CELLS[:1] if quick else POLICY_CELLS)
             for policy in POLICIES]
    for (label, name, robot, sensor, bounds, count, settings), policy in tqdm(
            cells, desc="step_policies", disable=not progress):
        count = 1 if quick else count
        settings = ("max_iterations=100",) if quick else settings
        scenario = default_scenario(name, *settings, "servo.gain=0.01",
                                    f"servo.step_policy={policy}", robot=robot, sensor=sensor)
        numbers["cells"][f"{label}/{policy}"] = {
            "cell": label, "policy": policy,
            **sweep_cell(scenario, sweep_offsets(count, 2026, *BOUNDS[bounds]))}
    return numbers


def render_step_policies(numbers: dict) -> list[tuple[str, str]]:
    cells = numbers["cells"]
    rows = []
    for label in dict.fromkeys(cell["cell"] for cell in cells.values()):
        row = [label]
        for policy in POLICIES:
            cell = cells[f"{label}/{policy}"]
            row.append(f"{success_text(cell)}, "
                       f"{count_fmt(cell['median_iterations'])} / "
                       f"{count_fmt(cell['p90_iterations'])} its, "
                       f"{count_fmt(cell.get('median_shape_error_mm'), 1)} mm")
        rows.append(row)
    return [
        ("title", "## The step policies (beyond the paper)"),
        ("setup", "alpha = 0.01 for both, the default profile otherwise; seeded targets "
                  "(the plates +-8 cm, +-0.35 rad; the cable +-7 cm, +-0.5 rad), the arm but "
                  "where the cell says; success: converged (every sample within the sensor's "
                  "bound, the robot at its command) with final ASE < 1 px; median / p90 "
                  "iterations and the median true shape error (the largest 3-D distance of "
                  "one of the object's points from where it was at the target) of the "
                  "successful runs."),
        ("table", table(["cell", "constant alpha = 0.01", "adaptive"], rows))]


#: (scenario, robot, sensor, target bounds) of sample_error_bounds: plates and the cable,
#: on the gantry and the arm, under each sensor.
BOUND_SCENES = (
    ("box", "gantry", "projected", "plate"), ("box", "arm", "projected", "plate"),
    ("l_shape", "gantry", "projected", "plate"), ("cable", "gantry", "projected", "cable"),
    ("cable", "arm", "projected", "cable"), ("box_arm", "arm", "rendered", "plate"),
    ("cable", "arm", "rendered", "cable"))
#: A run reached its target pose within this (m, rad): the pose a user asks of a camera.
REACHED = (0.005, 0.025)
#: As far as the servo goes: an ASE threshold nothing meets, no bound on the largest
#: sample, a stall after 60 iterations without 1 % progress, no recovery.
AS_FAR_AS_IT_GOES = ("servo.ase_threshold=0.01", "servo.max_sample_error_px=.inf",
                     "max_iterations=300", "servo.stall_iterations=60", "servo.recoveries=0")


def sample_floor(result: dict) -> dict:
    """The lowest largest-sample error a run reached (its floor, px), the iteration, and
    the pose error there (mm, mrad; planar)."""
    from diagrams.results import wrap_angle

    largest = np.array([np.nan if e is None else e for e in result["max_sample_error_px"]])
    i = int(np.nanargmin(largest))
    error = np.asarray(result["pose"][i]) - np.asarray(result["target_pose"])
    return {"floor_px": float(largest[i]), "iteration": i,
            "position_error_mm": float(1e3 * np.hypot(error[0], error[1])),
            "rotation_error_mrad": float(1e3 * abs(wrap_angle(error[2])))}


def reached(row: dict) -> bool:
    return row["position_error_mm"] <= 1e3 * REACHED[0] and \
        row["rotation_error_mrad"] <= 1e3 * REACHED[1]


def chosen_bounds(numbers: dict) -> dict:
    """Per sensor, the bound sample_error_bounds picks: the largest floor of its runs that
    reached their target pose, rounded up to a whole pixel (at least 1 px)."""
    bounds = {}
    for cell in numbers["cells"].values():
        floors = [row["floor_px"] for row in cell["rows"] if reached(row)]
        bounds[cell["sensor"]] = max(bounds.get(cell["sensor"], 1.0),
                                     float(np.ceil(max(floors, default=0.0))))
    return bounds


def sample_error_bounds(output: Path, quick: bool, progress: bool, targets: int = 20) -> dict:
    """How close to its target each sensor lets a contour come: every scene's seeded
    targets (default_targets' draws) servoed as far as the servo goes
    (``AS_FAR_AS_IT_GOES``), each run's floor (``sample_floor``)."""
    from benchmarks.cluster import scenario_job
    from benchmarks.experiments.common import run_all
    from benchmarks.target_sweep import sweep_offsets

    del output
    count = 1 if quick else targets
    jobs = {}
    for name, robot, sensor, bounds in BOUND_SCENES[:1] if quick else BOUND_SCENES:
        scenario = default_scenario(name, *AS_FAR_AS_IT_GOES, robot=robot, sensor=sensor)
        for j, offset in enumerate(sweep_offsets(count, 2026, *BOUNDS[bounds])):
            jobs[f"{name}/{robot}/{sensor}", j] = scenario_job(scenario, j, offset)
    results = run_all(dict(enumerate(jobs.values())), progress, "sample_error_bounds")
    numbers = {"targets": count, "reached_within": {"position_mm": 1e3 * REACHED[0],
                                                    "rotation_mrad": 1e3 * REACHED[1]},
               "cells": {}}
    for (cell, _), result in zip(jobs, results.values(), strict=True):
        name, robot, sensor = cell.split("/")
        entry = numbers["cells"].setdefault(cell, {"scene": name, "robot": robot,
                                                   "sensor": sensor, "rows": []})
        entry["rows"].append({**sample_floor(result), "status": result["status"]})
    return numbers


def render_sample_error_bounds(numbers: dict) -> list[tuple[str, str]]:
    from diagrams.sensors import Projected, Rendered

    defaults = {kind.kind: kind.max_sample_error_px for kind in (Projected, Rendered)}
    chosen = chosen_bounds(numbers)
    rows = []
    for cell in numbers["cells"].values():
        good = [row["floor_px"] for row in cell["rows"] if reached(row)]
        other = [row["floor_px"] for row in cell["rows"] if not reached(row)]
        rows.append([cell["scene"], cell["robot"], cell["sensor"],
                     f"{len(good)}/{len(cell['rows'])}",
                     count_fmt(np.median(good) if good else None, 2),
                     count_fmt(max(good) if good else None, 2),
                     count_fmt(np.median(other) if other else None, 2)])
    verdicts = [f"{sensor}: {bound:g} px" + (" (the default)" if defaults.get(sensor) == bound
                                             else f" (NOT the default {defaults.get(sensor)})")
                for sensor, bound in chosen.items()]
    within = numbers["reached_within"]
    return [
        ("title", "## The largest sample error: what each sensor resolves"),
        ("setup", f"{numbers['targets']} seeded targets per scene (default_targets' draws), "
                  "each servoed as far as the servo goes (ASE threshold 0.01 px, no bound on "
                  "the largest sample, a stall after 60 iterations without progress, no "
                  "recovery); a run's floor is the lowest largest-sample error it reached. "
                  f"Reached: within {within['position_mm']:g} mm and "
                  f"{within['rotation_mrad']:g} mrad of the target pose there."),
        ("table", table(["scene", "robot", "sensor", "reached", "median floor px (reached)",
                         "largest floor px (reached)", "median floor px (not reached)"],
                        rows)),
        ("verdict", "A sensor's bound on the largest sample error (beside the ASE rule, "
                    "`servo.max_sample_error_px` when not set) is the largest floor of its "
                    "runs that reached the target pose, rounded up to a whole pixel: "
                    + "; ".join(verdicts) + ".")]


EXPERIMENTS = (
    Experiment("default_targets", default_targets, render_default_targets),
    Experiment("step_policies", step_policies, render_step_policies),
    Experiment("sample_error_bounds", sample_error_bounds, render_sample_error_bounds),
)
