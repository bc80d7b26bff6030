"""The paper's servo comparisons (Sect. 5): the cable and the box with both control
laws against the baselines, an unreachable target; and, beyond the paper, sweeps of
random targets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.cluster import scenario_job
from benchmarks.experiments.common import (
    GANTRY_WORKSPACE,
    ExperimentOutput,
    compare_methods,
    paper_scenario,
    run_all,
)
from diagrams.run import run
from diagrams.station import record_contour_at


def cable_methods(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """Paper Fig. sim_singlearm_DLO_ASE: the cable, one reachable target, both control laws
    and the Fourier baseline; and with contour noise."""
    jobs = {}
    cases = [("pca-inverse", 0.0, 0.01, 0.0), ("pca-direct", 0.0, 0.01, 0.0),
             ("fourier", 0.0, 0.01, 0.0), ("pca-inverse, noise 0.01 L", 2.77, 0.01, 0.0),
             ("pca-inverse, noise 0.01 L, alpha 0.1", 2.77, 0.1, 0.0),
             ("pca-inverse, noise 0.01 L, excitation 0.2", 2.77, 0.01, 0.2),
             ("fourier, noise 0.01 L", 2.77, 0.01, 0.0)]
    for label, noise, gain, excitation in cases:
        scenario = paper_scenario(
            "cable", f"contour_noise_px={noise!r}", f"servo.gain={gain!r}",
            f"servo.excitation={excitation!r}", f"max_iterations={60 if quick else 1500}",
            robot="gantry", method=label.split(",")[0])
        jobs[label] = scenario_job(scenario, 0, (-0.08, 0.04, 0.5))
    runs = run_all(jobs, progress, "cable_methods")
    markdown, numbers = compare_methods(
        "Cable, reachable target (paper Figs. sim_singlearm_DLO, cable_sim3)", runs,
        output / "cable_methods.png",
        "Gantry, projected sensor, target (-8 cm, 4 cm, 0.5 rad). Noise: white Gaussian, "
        "sigma = 0.01 x the cable length in the image (0.5 m ~ 277 px -> 2.77 px), as the "
        "paper's Fig. cable_sim3. Fourier baseline: first-order coefficients (6 features), "
        "receding-horizon Jacobian, normalised control x a step of alpha x the cable length "
        "per iteration (`--method fourier`). Excitation: a seeded random motion of up to "
        "0.2 x the initial amplitudes added to every servo motion (not in the paper).")
    return ExperimentOutput(markdown, numbers)


def box_methods(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """Paper Fig. sim_singlearm_rigid_ASE: the box, two targets, both control laws and the
    image-moments baseline."""
    jobs = {}
    targets = {"target A": (0.05, 0.03, 0.2), "target B": (-0.06, 0.04, -0.3)}
    for target in targets:
        for method in ("pca-inverse", "pca-direct", "moments"):
            scenario = paper_scenario("box", f"max_iterations={60 if quick else 3000}",
                                      method=method)
            jobs[f"{target}, {method}"] = scenario_job(scenario, 0, targets[target])
    runs = run_all(jobs, progress, "box_methods")
    markdown, numbers = compare_methods(
        "Rigid box, two targets (paper Fig. sim_singlearm_rigid_ASE)", runs,
        output / "box_methods.png",
        f"Gantry, projected sensor, targets {targets}. Image-moments baseline: centroid and "
        "orientation, analytic interaction matrix from the calibrated camera, normalised "
        "control x a step of alpha x the box length per iteration (`--method moments`).")
    return ExperimentOutput(markdown, numbers)


def cable_unreachable(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """Paper Fig. cable_sim2: an unreachable target. The target is the contour of the
    same cable clamped 8 cm further along x: no motion of the held tip can give it."""
    quick_settings = ("max_iterations=80", "servo.stall_iterations=40") if quick else ()
    scenario = paper_scenario("cable", *quick_settings, robot="gantry")
    x, y, heading = scenario.object.left_tip
    other = paper_scenario("cable", f"object.left_tip={[x + 0.08, y, heading]}",
                           *GANTRY_WORKSPACE, robot="gantry")
    target = record_contour_at(other, other.initial_pose_array())
    with tqdm(total=1, desc="cable_unreachable", disable=not progress) as bar:
        result = run(scenario, 0, (0.0, 0.0, 0.0), target_contour=target)
        bar.update(1)
    markdown, numbers = compare_methods(
        "Cable, unreachable target (paper Fig. cable_sim2)", {"pca-inverse": result},
        output / "cable_unreachable.png",
        "Target: the contour of the same cable clamped 8 cm further along x (no tip "
        "motion reaches it). The run stops when the best ASE has not improved by "
        f"{100 * scenario.servo.stall_tolerance:g} % for {scenario.servo.stall_iterations} "
        "iterations.")
    lowest = float(np.min(result["ase"]))
    markdown += (f"\nIt gets stuck at ASE {result['ase'][-1]:.2f} px (lowest {lowest:.2f}, "
                 f"from {result['ase'][0]:.2f}), reported as {result['status']}. The paper: "
                 "stuck in a local minimum.\n")
    numbers["lowest_ase"] = lowest
    return ExperimentOutput(markdown, numbers)


SWEEP_CELLS = [  # (object, scenario, sensor, gain override, methods); all on the arm
    ("box", "box", "projected", None, ("pca-inverse", "pca-direct", "moments")),
    ("L-plate", "l_shape", "projected", None, ("pca-inverse", "pca-direct", "moments")),
    ("cable", "cable", "projected", None, ("pca-inverse", "pca-direct", "fourier")),
    ("box (handle)", "box_arm", "rendered", None, ("pca-inverse", "pca-direct", "moments")),
    ("cable", "cable", "rendered", 0.1, ("pca-inverse", "pca-direct", "fourier")),
]


def target_sweeps(output: Path, quick: bool, progress: bool,
                  targets: int = 50) -> ExperimentOutput:
    """Beyond the paper: per object, method and sensor, seeded random reachable targets
    (+-8 cm, +-0.35 rad; the cable +-7 cm, +-0.5 rad), LWR arm. Success = the paper's
    termination with final ASE < 1 px."""
    from benchmarks.target_sweep import run_sweep, summarize, sweep_offsets

    cells = SWEEP_CELLS[:1] if quick else SWEEP_CELLS
    count = 1 if quick else targets
    rows_md, numbers = [], {}
    for label, name, sensor, gain, methods in tqdm(cells, desc="target_sweeps",
                                                   disable=not progress):
        bounds = (0.07, 0.5) if name == "cable" else (0.08, 0.35)
        offsets = sweep_offsets(count, 2026, *bounds)
        for method in methods[:1] if quick else methods:
            settings = () if gain is None else (f"servo.gain={gain!r}",)
            scenario = paper_scenario(name, *settings, robot="arm", sensor=sensor,
                                      method=method)
            rows = run_sweep(scenario, offsets)
            summary = summarize(rows)
            numbers[f"{label}/{sensor}/{method}"] = {**summary, "rows": rows}
            rows_md.append(
                f"| {label} | {sensor} | {method} | {summary['successes']}/{summary['runs']} | "
                f"{summary['median_iterations']:.0f} | {summary['p90_iterations']:.0f} | "
                f"{summary['median_wall_s']:.1f} |")
    markdown = "\n".join([
        "## Random reachable targets (beyond the paper)", "",
        f"{count} seeded targets per cell, LWR arm; alpha as in each scenario (rendered cable "
        "0.1). Iterations include the M = 5 initialisation iterations.", "",
        "| object | sensor | method | success | median its | p90 its | median wall s |",
        "|---|---|---|---|---|---|---|", *rows_md, ""])
    return ExperimentOutput(markdown, numbers)
