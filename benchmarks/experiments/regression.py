"""Planar results unchanged: a fixed set of planar runs (every scene, method, rule, fault
kind and sensor the planar results rest on), each digested, compared with the digests the
code before the spatial servo produced (``docs/results/planar_reference.json``)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from benchmarks.experiments.common import Experiment, default_scenario, run_all, table
from diagrams.results import strict_json
from systems.fault_injector import Fault

#: The digests of the code before the spatial servo (commit d6c4a12), by this module.
REFERENCE = Path(__file__).resolve().parents[2] / "docs" / "results" / "planar_reference.json"
#: What a digest leaves out: wall times (machine-dependent) and the scenario's parameters
#: (new fields were added, with defaults that change nothing planar).
UNDIGESTED = ("wall_time_s", "servo_wall_time_s", "params")
#: (label, scenario, kinds, settings, seed, target offset, faults).
CASES = (
    ("box", "box", {}, (), 0, (0.05, 0.03, 0.2), ()),
    ("box, paper rule", "box", {}, ("servo.termination=paper", "servo.recoveries=0"), 0,
     (0.05, 0.03, 0.2), ()),
    ("box, pca-direct", "box", {"method": "pca-direct"}, (), 1, (-0.06, 0.04, -0.3), ()),
    ("box, moments", "box", {"method": "moments"}, (), 0, (0.05, 0.03, 0.2), ()),
    ("box, pca-broyden", "box", {"method": "pca-broyden"}, ("max_iterations=200",), 0,
     (0.05, 0.03, 0.2), ()),
    ("box, constant alpha", "box", {}, ("servo.step_policy=constant",), 2,
     (0.05, -0.03, 0.2), ()),
    ("box, excitation", "box", {}, ("servo.excitation=0.2", "max_iterations=200"), 0,
     (0.05, 0.03, 0.2), ()),
    ("box, garbage frames", "box", {}, (), 0, (0.05, 0.03, 0.2), ("garbage:0.05",)),
    ("box, frozen camera", "box", {}, (), 0, (0.05, 0.03, 0.2), ("freeze@100",)),
    ("box, nudge, paper rule", "box", {}, ("servo.termination=paper", "servo.recoveries=0"),
     0, (0.05, 0.03, 0.2), ("nudge:20@100",)),
    ("box, repeated frames", "box", {}, (), 0, (0.05, 0.03, 0.2), ("repeat:0.3",)),
    ("box, NaN and stale frames", "box", {}, ("max_iterations=300",), 0, (0.05, 0.03, 0.2),
     ("nan:0.1", "stale:2")),
    ("box, arm, measured poses", "box", {"robot": "arm"},
     ("estimator_pose=measured", "max_iterations=200"), 0, (0.03, 0.02, 0.1), ()),
    ("cable", "cable", {}, ("max_iterations=400",), 0, (-0.08, 0.04, 0.5), ()),
    ("cable, fourier", "cable", {"robot": "gantry", "method": "fourier"}, (), 0,
     (-0.08, 0.04, 0.5), ()),
    ("cable, the paper's noise", "cable", {"robot": "gantry"},
     ("contour_noise_px=2.77", "max_iterations=250"), 0, (-0.08, 0.04, 0.5), ()),
    ("cable, rendered", "cable", {"robot": "gantry", "sensor": "rendered"},
     ("max_iterations=80",), 0, (-0.08, 0.04, 0.5), ()),
    ("box_arm, rendered", "box_arm", {}, ("max_iterations=80",), 1, (0.03, 0.02, 0.1), ()),
    ("box_marker", "box_marker", {}, ("max_iterations=50",), 0, (0.03, 0.02, 0.1), ()),
    ("l_shape", "l_shape", {}, ("max_iterations=150",), 0, (0.03, 0.02, 0.1), ()),
    ("sponge", "sponge", {}, ("max_iterations=60",), 0, None, ()),
    ("move_and_shape_1", "move_and_shape_1", {}, ("max_iterations=40",), 0, None, ()),
)


def digest(result: dict) -> str:
    """sha256 of a run's result without ``UNDIGESTED`` (strict JSON, sorted keys)."""
    kept = {key: value for key, value in result.items() if key not in UNDIGESTED}
    text = json.dumps(strict_json(kept), sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def case_digests(quick: bool = False, progress: bool = False, labels=None) -> dict:
    """{label: {status, iterations, final_ase, digest}} of ``CASES`` (quick: the first;
    ``labels``: those only)."""
    from benchmarks.cluster import scenario_job

    cases = CASES[:1] if quick else [case for case in CASES
                                     if labels is None or case[0] in labels]
    jobs = {}
    for label, name, kinds, settings, seed, offset, faults in cases:
        scenario = default_scenario(name, *settings, **kinds)
        jobs[label] = scenario_job(scenario, seed, offset,
                                   faults=[Fault.parse(text) for text in faults])
    results = run_all(jobs, progress, "planar_regression")
    return {label: {"status": result["status"], "iterations": result["iterations"],
                    "final_ase": result["final_ase"], "digest": digest(result)}
            for label, result in results.items()}


def planar_regression(output: Path, quick: bool, progress: bool) -> dict:
    """The planar cases run now, against the reference digests."""
    del output
    reference = json.loads(REFERENCE.read_text()) if REFERENCE.is_file() else {}
    cases = case_digests(quick, progress)
    for label, case in cases.items():
        known = reference.get(label)
        case["identical"] = None if known is None else known["digest"] == case["digest"]
    return {"reference": REFERENCE.name, "cases": cases,
            "identical": sum(case["identical"] is True for case in cases.values())}


def render_planar_regression(numbers: dict) -> list[tuple[str, str]]:
    verdict = {True: "identical", False: "**different**", None: "no reference"}
    rows = [[label, case["status"], case["iterations"], f"{case['final_ase']:.3f}",
             verdict[case["identical"]]] for label, case in numbers["cases"].items()]
    return [
        ("title", "## Planar regression: the spatial servo changes no planar result"),
        ("setup", f"{len(rows)} planar runs (every scene, method, termination rule, fault kind "
                  "and sensor), each result digested (sha256 of result.json but the wall "
                  f"times and the parameters) and compared with `{numbers['reference']}`, "
                  "the digests of the code before the spatial servo: "
                  f"{numbers['identical']} of {len(rows)} identical."),
        ("table", table(["case", "status", "iterations", "final ASE px", "against the "
                         "reference"], rows))]


EXPERIMENTS = (Experiment("planar_regression", planar_regression, render_planar_regression),)
