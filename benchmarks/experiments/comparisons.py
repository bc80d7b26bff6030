"""The paper's servo comparisons (Sect. 5): the cable and the box with both control laws
against the baselines, an unreachable target; and, beyond the paper, sweeps of random
targets. Each runs the paper profile under both readings of its control normalisation
(``READINGS``) and says which reproduces the paper's claims."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.cluster import scenario_job
from benchmarks.experiments.common import (
    CLAIM_MARGIN,
    CLAIM_SEEDS,
    GANTRY_WORKSPACE,
    READINGS,
    UNDECIDED,
    Experiment,
    claim_text,
    count_fmt,
    paired_verdict,
    paper_scenario,
    plot_runs,
    px,
    run_all,
    run_summary,
    runs_table,
    table,
)
from diagrams.run import run
from diagrams.station import record_contour_at

CABLE_TARGET = (-0.08, 0.04, 0.5)
#: sigma = 0.01 x the cable length in the image (0.5 m ~ 277 px), the paper's Fig. cable_sim3.
PAPER_NOISE_PX = 2.77
#: (label, method, contour noise px) of cable_methods.
CABLE_CASES = (("pca-inverse", "pca-inverse", 0.0), ("pca-direct", "pca-direct", 0.0),
               ("fourier", "fourier", 0.0),
               ("pca-inverse, noise 0.01 L", "pca-inverse", PAPER_NOISE_PX),
               ("fourier, noise 0.01 L", "fourier", PAPER_NOISE_PX))
BOX_TARGETS = {"target A": (0.05, 0.03, 0.2), "target B": (-0.06, 0.04, -0.3)}
BOX_METHODS = ("pca-inverse", "pca-direct", "moments")


def _reading_jobs(cases, progress: bool, desc: str, output: Path, seeds) -> dict:
    """The runs of cases {label: (scenario name, target offset, settings, kinds)} under
    each reading and each of ``seeds``: {"readings": {reading: {label: run_summary of the
    first seed}}, "over_seeds": {reading: {label: {"iterations": [...], "converged":
    [...]}}}}; a baseline's runs are the same under both readings (it is always normalised)
    and run once. The ASE figure shows the first reading's runs of the first seed."""
    jobs, labels = {}, {}
    for control in READINGS:
        for label, (name, offset, settings, kinds) in cases.items():
            baseline = kinds.get("method") in ("fourier", "moments")
            key = f"{label} | {'both' if baseline else control}"
            labels[control, label] = key
            scenario = paper_scenario(name, *settings, control=control, **kinds)
            for seed in seeds:
                jobs.setdefault(f"{key} | seed {seed}", scenario_job(scenario, seed, offset))
    results = run_all(jobs, progress, desc)

    def runs(control, label):
        return [results[f"{labels[control, label]} | seed {seed}"] for seed in seeds]

    plot_runs({label: runs(READINGS[0], label)[0] for label in cases}, output / f"{desc}.png")
    return {"seeds": list(seeds),
            "readings": {control: {label: run_summary(runs(control, label)[0])
                                   for label in cases} for control in READINGS},
            "over_seeds": {control: {label: {
                "iterations": [run["iterations"] for run in runs(control, label)],
                "converged": [_converged(run) for run in runs(control, label)]}
                for label in cases} for control in READINGS}}


def cable_methods(output: Path, quick: bool, progress: bool) -> dict:
    """Paper Fig. sim_singlearm_DLO_ASE and cable_sim3: the cable, one reachable target,
    both control laws and the Fourier baseline, without and with contour noise, over
    ``CLAIM_SEEDS`` (two in the quick version)."""
    cap = 60 if quick else 1500
    cases = {label: ("cable", CABLE_TARGET, (f"max_iterations={cap}",
                                             f"contour_noise_px={noise!r}"),
                     {"robot": "gantry", "method": method})
             for label, method, noise in CABLE_CASES}
    seeds = CLAIM_SEEDS[:2] if quick else CLAIM_SEEDS
    return {"cap": cap, **_reading_jobs(cases, progress, "cable_methods", output, seeds)}


def _converged(run: dict) -> bool:
    return bool(run["converged"] and run["final_ase"] is not None and run["final_ase"] < 1.0)


def _its(over_seeds: dict, label: str) -> list[int | None]:
    """Iterations to convergence of a case over the seeds (None where it did not)."""
    runs = over_seeds[label]
    return [its if ok else None for its, ok in zip(runs["iterations"], runs["converged"],
                                                   strict=True)]


#: Fewer seeds than this where both methods converged decide nothing about who is faster.
MIN_PAIRS = 5


def faster(a: list, b: list, margin: float = CLAIM_MARGIN) -> dict:
    """``paired_verdict`` of iterations ``a`` against ``b`` on the seeds where both
    converged (None: did not). On fewer than ``MIN_PAIRS`` of them, the one that converged
    on ``MIN_PAIRS`` more seeds is the faster (the other hardly ever arrives), else it is
    undecided. How often each converged is the tables' other column."""
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
    if len(pairs) >= MIN_PAIRS:
        return paired_verdict(*zip(*pairs, strict=True), margin=margin)
    lead = sum(x is not None for x in a) - sum(y is not None for y in b)
    verdict = "lower" if lead >= MIN_PAIRS else "higher" if lead <= -MIN_PAIRS else "tie"
    return {"verdict": verdict, "decided": verdict != "tie", "seeds": len(pairs)}


def cable_claims(over_seeds: dict) -> list[tuple[str, str]]:
    """The paper's claims on the cable (its Fig. sim_singlearm_DLO_ASE and cable_sim3),
    judged on one reading's runs over the seeds: who is faster by iterations to
    convergence (paired by seed where both converged, ``faster``), whether ours converges
    under noise on every seed."""
    def its(label):
        return _its(over_seeds, label)

    noisy = over_seeds["pca-inverse, noise 0.01 L"]["converged"]
    under_noise = "reproduced" if all(noisy) else "not reproduced" if not any(noisy) else \
        f"partly ({sum(noisy)} of {len(noisy)} seeds)"
    return [("ours faster than Fourier (both laws)",
             claim_text([faster(its(m), its("fourier")) for m in ("pca-inverse", "pca-direct")],
                        "lower")),
            ("inverse faster than direct",
             claim_text([faster(its("pca-inverse"), its("pca-direct"))], "lower")),
            ("ours converges under noise sigma = 0.01 L", under_noise)]


def _claims_table(claims: dict) -> str:
    """{reading: [(claim, verdict text)]} as a table: claim | reading ..."""
    names = [claim for claim, _ in next(iter(claims.values()))]
    return table(["the paper's claim", *(f"{reading} control" for reading in claims)],
                 [[name, *(dict(rows)[name] for rows in claims.values())] for name in names])


def _seeds_table(numbers: dict, reading: str) -> str:
    """A reading's runs: the first seed's (as the paper's single run) and, over all the
    seeds, how many converged and their median iterations."""
    first, over = numbers["readings"][reading], numbers["over_seeds"][reading]
    rows = []
    for label, summary in first.items():
        runs = over[label]
        converged = [its for its, ok in zip(runs["iterations"], runs["converged"], strict=True)
                     if ok]
        rows.append([label, summary["status"], summary["iterations"],
                     px(summary["initial_ase"], 2), px(summary["final_ase"]),
                     f"{len(converged)}/{len(runs['converged'])}",
                     count_fmt(float(np.median(converged)) if converged else None)])
    return table(["run", f"seed {numbers['seeds'][0]}: status", "iterations", "ASE_0",
                  "final ASE", "converged (seeds)", "median its"], rows)


def _claims_setup(numbers: dict) -> str:
    return (f"The claims are judged over {len(numbers['seeds'])} seeds of the initial motions, "
            "by iterations to convergence paired by seed, on the seeds where both runs "
            f"converged (on fewer than {MIN_PAIRS}, the one that converged on {MIN_PAIRS} more "
            "seeds is the faster; how often each converged is in the tables): "
            "one method faster than another when the mean relative difference exceeds "
            f"{CLAIM_MARGIN:.0%}, a tie within it, *undecided* when the mean is within two "
            "standard errors of that bound (another set of runs might say otherwise).")


def _methods_parts(numbers: dict, name: str, title: str, setup: str, claims) -> list:
    """A method comparison's section: its setup, each reading's table over the seeds, the
    claims (``claims(over_seeds)`` per reading) and the first seed's figure."""
    readings = numbers["readings"]
    return [("title", title), ("setup", f"{setup} {_claims_setup(numbers)}"),
            *((f"table_{reading}", f"{reading} control:\n\n" + _seeds_table(numbers, reading))
              for reading in readings),
            ("claims", _claims_table({reading: claims(numbers["over_seeds"][reading])
                                      for reading in readings})),
            ("figure", f"![ASE]({name}.png) ({READINGS[0]} control, seed "
                       f"{numbers['seeds'][0]})")]


def render_cable_methods(numbers: dict) -> list[tuple[str, str]]:
    return _methods_parts(
        numbers, "cable_methods",
        "## Cable, reachable target (paper Figs. sim_singlearm_DLO, cable_sim3)",
        "Gantry, projected sensor, target (-8 cm, 4 cm, 0.5 rad), the paper profile. Noise: "
        "white Gaussian, sigma = 0.01 x the cable length in the image (0.5 m ~ 277 px -> "
        f"{PAPER_NOISE_PX} px), as the paper's Fig. cable_sim3. Fourier baseline: first-order "
        "coefficients (6 features), receding-horizon Jacobian, normalised control x a step of "
        "alpha x the cable length per iteration, the same under both readings.", cable_claims)


def box_methods(output: Path, quick: bool, progress: bool) -> dict:
    """Paper Fig. sim_singlearm_rigid_ASE: the box, two targets, both control laws and the
    image-moments baseline, over ``CLAIM_SEEDS`` (two in the quick version)."""
    cap = 60 if quick else 3000
    cases = {f"{target}, {method}": ("box", offset, (f"max_iterations={cap}",),
                                     {"method": method})
             for target, offset in BOX_TARGETS.items() for method in BOX_METHODS}
    seeds = CLAIM_SEEDS[:2] if quick else CLAIM_SEEDS
    return {"cap": cap, **_reading_jobs(cases, progress, "box_methods", output, seeds)}


#: "Similar within 1.5x": a relative difference (b - a) / mean of at most 0.4.
SIMILAR_MARGIN = 0.4


def box_claims(over_seeds: dict) -> list[tuple[str, str]]:
    """The paper's claims on the box (its Fig. sim_singlearm_rigid_ASE), over both targets
    and the seeds, paired where the runs compared converged: moments slightly faster than
    the better of our laws; both our laws similar (within a factor 1.5: a tie at
    ``SIMILAR_MARGIN``)."""
    def its(method):
        return [n for target in BOX_TARGETS for n in _its(over_seeds, f"{target}, {method}")]

    ours = [None if a is None or b is None else min(a, b)
            for a, b in zip(its("pca-inverse"), its("pca-direct"), strict=True)]
    similar = faster(its("pca-inverse"), its("pca-direct"), SIMILAR_MARGIN)
    similar_text = UNDECIDED if not similar["decided"] else \
        "reproduced" if similar["verdict"] == "tie" else "not reproduced"
    return [("image moments slightly faster than ours",
             claim_text([faster(its("moments"), ours)], "lower")),
            ("both control laws similar (within 1.5x)", similar_text)]


def render_box_methods(numbers: dict) -> list[tuple[str, str]]:
    return _methods_parts(
        numbers, "box_methods", "## Rigid box, two targets (paper Fig. sim_singlearm_rigid_ASE)",
        f"Gantry, projected sensor, the paper profile, targets {BOX_TARGETS}. Image-moments "
        "baseline: centroid and orientation, analytic interaction matrix from the calibrated "
        "camera, normalised control x a step of alpha x the box length per iteration.",
        box_claims)


def cable_unreachable(output: Path, quick: bool, progress: bool) -> dict:
    """Paper Fig. cable_sim2: an unreachable target. The target is the contour of the
    same cable clamped 8 cm further along x: no motion of the held tip can give it."""
    quick_settings = ("max_iterations=80", "servo.stall_iterations=40") if quick else ()
    numbers, runs = {"readings": {}}, {}
    for control in tqdm(READINGS, desc="cable_unreachable", disable=not progress):
        scenario = paper_scenario("cable", *quick_settings, control=control, robot="gantry")
        x, y, heading = scenario.object.left_tip
        other = paper_scenario("cable", f"object.left_tip={[x + 0.08, y, heading]}",
                               *GANTRY_WORKSPACE, robot="gantry")
        target = record_contour_at(other, other.initial_pose_array())
        runs[control] = run(scenario, 0, (0.0, 0.0, 0.0), target_contour=target)
        ase = [a for a in runs[control]["ase"] if a is not None]
        numbers["readings"][control] = {**run_summary(runs[control]),
                                        "lowest_ase": float(np.min(ase)),
                                        "last_ase": float(ase[-1])}
        numbers["stall_iterations"] = scenario.servo.stall_iterations
    plot_runs({f"pca-inverse ({control})": result for control, result in runs.items()},
              output / "cable_unreachable.png")
    return numbers


def render_cable_unreachable(numbers: dict) -> list[tuple[str, str]]:
    readings = numbers["readings"]
    stuck = {reading: not _converged(run) for reading, run in readings.items()}
    return [
        ("title", "## Cable, unreachable target (paper Fig. cable_sim2)"),
        ("setup", "Target: the contour of the same cable clamped 8 cm further along x (no tip "
                  "motion reaches it); the paper profile. The run stops when the best ASE has "
                  f"not improved by 1 % for {numbers['stall_iterations']} iterations."),
        ("table", runs_table({f"pca-inverse, {reading} control": run
                              for reading, run in readings.items()})),
        ("verdict", " ".join(
            f"{reading.capitalize()} control: stuck at ASE {run['last_ase']:.2f} px (lowest "
            f"{run['lowest_ase']:.2f}, from {run['initial_ase']:.2f}), {run['status']}: the "
            f"paper's local minimum {'reproduced' if stuck[reading] else 'not reproduced'}."
            for reading, run in readings.items())),
        ("figure", "![ASE](cable_unreachable.png)")]


SWEEP_CELLS = [  # (object, scenario, sensor, methods); all on the arm
    ("box", "box", "projected", ("pca-inverse", "pca-direct", "moments")),
    ("L-plate", "l_shape", "projected", ("pca-inverse", "pca-direct", "moments")),
    ("cable", "cable", "projected", ("pca-inverse", "pca-direct", "fourier")),
    ("box (handle)", "box_arm", "rendered", ("pca-inverse", "pca-direct", "moments")),
    ("cable", "cable", "rendered", ("pca-inverse", "pca-direct", "fourier")),
]
#: Target bounds (max translation m, max rotation rad): the cable's, the plates'.
SWEEP_BOUNDS = {"cable": (0.07, 0.5), "plate": (0.08, 0.35)}


def target_sweeps(output: Path, quick: bool, progress: bool, targets: int = 50) -> dict:
    """Beyond the paper: per object, method and sensor, seeded random reachable targets
    (+-8 cm, +-0.35 rad; the cable +-7 cm, +-0.5 rad), the arm, the paper profile, both
    readings (a baseline's cells run once). Success = the paper's termination with final
    ASE < 1 px."""
    from benchmarks.target_sweep import run_sweep, summarize, sweep_offsets

    del output
    cells = SWEEP_CELLS[:1] if quick else SWEEP_CELLS
    count = 1 if quick else targets
    numbers = {"targets": count, "cells": {}}
    for label, name, sensor, methods in tqdm(cells, desc="target_sweeps", disable=not progress):
        offsets = sweep_offsets(count, 2026, *SWEEP_BOUNDS["cable" if name == "cable"
                                                           else "plate"])
        for method in methods[:1] if quick else methods:
            baseline = method in ("fourier", "moments")
            for control in READINGS[:1] if baseline else READINGS:
                scenario = paper_scenario(name, control=control, robot="arm", sensor=sensor,
                                          method=method)
                rows = run_sweep(scenario, offsets)
                numbers["cells"][f"{label}/{sensor}/{method}/{control}"] = {
                    "object": label, "sensor": sensor, "method": method,
                    "control": "both" if baseline else control, **summarize(rows),
                    "rows": rows}
    return numbers


def render_target_sweeps(numbers: dict) -> list[tuple[str, str]]:
    rows = [[cell["object"], cell["sensor"], cell["method"], cell["control"],
             f"{cell['successes']}/{cell['runs']}", count_fmt(cell["median_iterations"]),
             count_fmt(cell["p90_iterations"]), count_fmt(cell.get("median_shape_error_mm"), 1),
             count_fmt(cell.get("max_shape_error_mm"), 1), count_fmt(cell["median_wall_s"], 1)]
            for cell in numbers["cells"].values()]
    return [
        ("title", "## Random reachable targets (beyond the paper)"),
        ("setup", f"{numbers['targets']} seeded targets per cell, the arm, the paper profile "
                  "(alpha 0.01); a baseline moves the same under both readings. Success: "
                  "the paper's termination, met with the arm at its command, with final ASE < "
                  "1 px; iterations (the M = 5 initialisation included) and true shape "
                  "errors (the largest 3-D distance of one of the object's points from where "
                  "it was at the target) of the successful runs."),
        ("table", table(["object", "sensor", "method", "control", "success", "median its",
                         "p90 its", "median shape error mm", "largest shape error mm",
                         "median wall s"], rows))]


EXPERIMENTS = (
    Experiment("cable_methods", cable_methods, render_cable_methods),
    Experiment("box_methods", box_methods, render_box_methods),
    Experiment("cable_unreachable", cable_unreachable, render_cable_unreachable),
    Experiment("target_sweeps", target_sweeps, render_target_sweeps),
)
