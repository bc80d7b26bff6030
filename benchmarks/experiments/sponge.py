"""The sponge (paper Sect. 6): shape servoing of a deformable closed contour over random
targets, and the paper's two "move and shape" experiments."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.common import (
    ExperimentOutput,
    paper_scenario,
    plot_terminated,
    px,
)
from diagrams.overrides import Override
from diagrams.run import run
from diagrams.station import OpenLoop, make_station

SPONGE_SENSORS = (("projected", None), ("rendered", 0.1))  # (sensor, gain override)
#: (label, scenario, robot, sensor, gain override) of the sponge sweeps.
SPONGE_CELLS = (("gantry, projected", "sponge", "gantry", "projected", None),
                ("gantry, rendered", "sponge", "gantry", "rendered", 0.1),
                ("LWR by a handle, rendered", "sponge_arm", "lwr", "rendered", None))


def sponge_targets(output: Path, quick: bool, progress: bool,
                   targets: int = 10) -> ExperimentOutput:
    """The sponge (paper Sect. 6, shape servoing of a deformable closed contour): seeded
    random targets (+-2 cm, +-0.2 rad) per sensor, gantry; success = the paper's
    termination with final ASE < 1 px; the cost of an iteration against the rigid box."""
    from benchmarks.target_sweep import run_sweep, summarize, sweep_offsets

    count = 1 if quick else targets
    offsets = sweep_offsets(count, 2026, 0.02, 0.2)
    rows_md, numbers = [], {}
    box = paper_scenario("box", "max_iterations=60")
    box_run = run(box, 0, (0.05, 0.03, 0.2))
    box_ms = 1e3 * box_run["servo_wall_time_s"] / len(box_run["ase"])
    for label, name, robot, sensor, gain in tqdm(SPONGE_CELLS[:1] if quick else SPONGE_CELLS,
                                                 desc="sponge_targets", disable=not progress):
        settings = [*(() if gain is None else (f"servo.gain={gain!r}",)),
                    *(("max_iterations=40",) if quick else ())]
        scenario = paper_scenario(name, *settings, robot=robot, sensor=sensor,
                                  method="pca-inverse")
        rows = run_sweep(scenario, offsets)
        summary = summarize(rows)
        iteration_ms = float(np.median([1e3 * row["servo_wall_time_s"] / max(row["frames"], 1)
                                        for row in rows]))
        numbers[label] = {**summary, "rows": rows, "iteration_ms": iteration_ms}
        shape = [np.hypot(*row["final_pose_error"][:2]) * 1e3 for row in rows
                 if row["converged"]]
        stalled = sum(row["status"] == "stalled" and row["final_ase"] < 1.0 for row in rows)
        rows_md.append(
            f"| {label} | {summary['successes']}/{summary['runs']} ({stalled} stalled below "
            f"1 px) | "
            f"{summary['median_iterations']:.0f} | {summary['p90_iterations']:.0f} | "
            f"{np.median([row['final_ase'] for row in rows]):.2f} | "
            f"{np.median(shape) if shape else float('nan'):.1f} | {iteration_ms:.0f} |")
    numbers["box_iteration_ms"] = box_ms
    markdown = "\n".join([
        "## The sponge: shape servoing (paper Sect. 6)", "",
        f"{count} seeded targets per cell (+-2 cm, +-0.2 rad), the far end clamped; alpha "
        "0.01 projected, 0.1 rendered; the LWR holds the sponge by a handle (`sponge_arm`). "
        "Success: the paper's termination with final ASE < 1 px. Final shape error: the "
        "gripper's distance from the target pose (the clamp fixes the rest). One servo "
        f"iteration of the rigid box (gantry, projected) costs {box_ms:.1f} ms here.",
        "", "| robot, sensor | success | median its | p90 its | median final ASE px | "
        "median pose error mm | ms / iteration |", "|---|---|---|---|---|---|---|",
        *rows_md, ""])
    return ExperimentOutput(markdown, numbers)


def contact_deformation(scenario, final_pose, contour) -> float:
    """Max distance (px) between ``contour`` and the contour the sponge would have at
    ``final_pose`` in free space (the contact arm removed): > 2 px means the contact
    shaped it."""
    free = scenario.with_overrides([Override.set("contact_arm=null")])
    loop = OpenLoop(make_station(free))
    loop.move_to(final_pose, scenario.settle_time)
    return float(np.max(np.linalg.norm((loop.read("contour") - contour).reshape(-1, 2),
                                       axis=1)))


def move_and_shape(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """The paper's "move and shape" (its two rows): the sponge, free but for the gripper,
    moved into contact with a second, fixed arm and shaped against it; both sensors."""
    runs, lines = {}, []
    cases = [(f"move_and_shape_{n}", sensor, gain) for n in (1, 2)
             for sensor, gain in SPONGE_SENSORS]
    for name, sensor, gain in tqdm(cases[:1] if quick else cases, desc="move_and_shape",
                                   disable=not progress):
        settings = [*(() if gain is None else (f"servo.gain={gain!r}",)),
                    *(("max_iterations=20",) if quick else ())]
        scenario = paper_scenario(name, *settings, sensor=sensor)
        result = run(scenario, 0, log_contours=True)
        end = result["iterations"]
        contact = contact_deformation(scenario, np.asarray(result["pose"][end]),
                                      np.asarray(result["contour"][end]))
        runs[f"{name}, {sensor}"] = result
        lines.append(f"| {name} | {sensor} | {result['status']} | {result['iterations']} | "
                     f"{px(result['ase'][0], 2)} | {px(result['final_ase'])} | {contact:.1f} "
                     f"({'contact' if contact > 2.0 else 'no contact'}) |")
        result["contact_deformation_px"] = contact
        result.pop("contour")
    figure = output / "move_and_shape.png"
    plot_terminated(runs, figure)
    markdown = "\n".join([
        "## Move and shape (paper Sect. 6, two rows)", "",
        "The sponge held at one end by the gantry, otherwise free; a second KUKA LWR IV fixed "
        "in the workspace (joints locked), its tool a post on the table. The target contour is "
        "recorded after pressing the sponge into the post; the servo starts in free space. "
        "Contact: the final contour's largest distance from the contour of the sponge at the "
        "same gripper pose without the post.", "",
        "| scenario | sensor | status | iterations | ASE_0 | final ASE | contact deformation "
        "px |", "|---|---|---|---|---|---|---|", *lines, "", f"![ASE]({figure.name})", ""])
    numbers = {label: {key: result[key] for key in (
        "status", "iterations", "final_ase", "final_pose_error", "contact_deformation_px",
        "ase")} for label, result in runs.items()}
    return ExperimentOutput(markdown, numbers)
