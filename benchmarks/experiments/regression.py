"""Planar results unchanged: a fixed set of planar runs (every scene, method, rule, fault
kind and sensor the planar results rest on), each compared with a committed reference run
(``docs/results/planar_reference.json``) within stated tolerances.

A run is compared by what it does, not by the text of its floats: the outcome, the
iteration counts and the servo's status at every iteration up to termination must be
equal; the ASE and the commanded pose at every iteration must agree within ``Tolerance``
(numbers that differ in the last digits from one CPU or BLAS kernel to the next, measured
under four OpenBLAS kernels on one machine: docs/results.md "Planar regression"). A case
whose outcome is decided by round-off (a rule met or not on a change of a thousandth of a
pixel) is named ``MARGINAL`` with why; it is compared on the iterations before that and
may end in either of the outcomes it names. ``python -m benchmarks.planar_reference``
writes the reference, with the reason it changed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks.experiments.common import Experiment, default_scenario, run_all, table
from systems.fault_injector import Fault

REFERENCE = Path(__file__).resolve().parents[2] / "docs" / "results" / "planar_reference.json"
#: The cable's cases' target (the README's): one the servo reaches, every sample within the
#: bound. (-8 cm, 4 cm, 0.5 rad), the paper's, ends in a local minimum whose stalls and
#: recoveries part from one BLAS kernel to the next: a regression case must not.
CABLE_TARGET = (-0.04, -0.03, 0.5)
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
    ("cable", "cable", {}, ("max_iterations=400",), 0, CABLE_TARGET, ()),
    ("cable, fourier", "cable", {"robot": "gantry", "method": "fourier"}, (), 0,
     CABLE_TARGET, ()),
    ("cable, the paper's noise", "cable", {"robot": "gantry"},
     ("contour_noise_px=2.77", "max_iterations=250"), 0, CABLE_TARGET, ()),
    ("cable, rendered", "cable", {"robot": "gantry", "sensor": "rendered"},
     ("max_iterations=80",), 0, CABLE_TARGET, ()),
    ("box_arm, rendered", "box_arm", {}, ("max_iterations=80",), 1, (0.03, 0.02, 0.1), ()),
    ("box_marker", "box_marker", {}, ("max_iterations=50",), 0, (0.03, 0.02, 0.1), ()),
    ("l_shape", "l_shape", {}, ("max_iterations=150",), 0, (0.03, 0.02, 0.1), ()),
    ("sponge", "sponge", {}, ("max_iterations=60",), 0, None, ()),
    ("move_and_shape_1", "move_and_shape_1", {}, ("max_iterations=40",), 0, None, ()),
)


@dataclass(frozen=True)
class Tolerance:
    """How closely a run must repeat its reference.

    ``ase_rtol`` and ``ase_atol`` (px): |ASE - ASE_ref| <= atol + rtol |ASE_ref| at every
    compared iteration; ``pose_atol`` (m, rad): the commanded pose's largest coordinate
    difference; ``compared``: the iterations compared (None: all of them); ``outcomes``:
    for a marginal case, the outcomes it may end in (then its iteration counts are free);
    ``why``: what makes it marginal."""

    ase_rtol: float = 1e-6
    ase_atol: float = 1e-9
    pose_atol: float = 1e-6
    compared: int | None = None
    outcomes: tuple[str, ...] = ()
    why: str = ""

    @property
    def marginal(self) -> bool:
        return bool(self.outcomes)


#: Every case but the marginal ones: bounds far above what other kernels change
#: (``planar_reference.json``'s ``kernels``, docs/results.md) and far below a change of
#: behaviour.
EXACT = Tolerance()
#: The cases whose outcome round-off decides, each with why and what is compared.
MARGINAL = {
    "box, NaN and stale frames": Tolerance(
        compared=60, outcomes=("max_iterations", "stalled", "converged"),
        why="dropped and late frames keep it near the gate's outlier and rest thresholds for "
            "300 iterations: runs part after about 100 iterations from one kernel to the "
            "next; compared on the first 60"),
    "move_and_shape_1": Tolerance(
        ase_rtol=0.02, pose_atol=1e-3, compared=15, outcomes=("max_iterations", "converged"),
        why="the contact's friction makes the sponge's last millimetres depend on round-off "
            "(the ASE then falls or rises by a thousandth of a pixel, which meets the "
            "termination rule or not); compared on the first 15 iterations, within 2 %"),
}


def tolerance(label: str) -> Tolerance:
    return MARGINAL.get(label, EXACT)


def reference_record(result: dict) -> dict:
    """What a reference keeps of a run: its outcome and counts, and per iteration its
    ASE, status and commanded pose."""
    return {key: result[key] for key in ("status", "iterations", "termination_iteration",
                                         "final_ase", "ase", "servo_status", "pose_command")}


def differences(found: dict, known: dict, allowed: Tolerance) -> list[str]:
    """How ``found`` (a ``reference_record``) departs from ``known`` beyond ``allowed``
    (empty: it repeats it)."""
    problems = []
    if allowed.marginal:
        if found["status"] not in allowed.outcomes:
            problems.append(f"ended {found['status']}, not one of {list(allowed.outcomes)}")
    else:
        for key in ("status", "iterations", "termination_iteration"):
            if found[key] != known[key]:
                problems.append(f"{key} {found[key]} against {known[key]}")
    limit = min(len(found["ase"]), len(known["ase"]))
    if not allowed.marginal and len(found["ase"]) != len(known["ase"]):
        problems.append(f"{len(found['ase'])} iterations logged against {len(known['ase'])}")
    if allowed.compared is not None:
        limit = min(limit, allowed.compared)
    decided = min(limit, found["iterations"], known["iterations"])
    for i in range(decided):
        if found["servo_status"][i] != known["servo_status"][i]:
            problems.append(f"iteration {i}: {found['servo_status'][i]} against "
                            f"{known['servo_status'][i]}")
            break
    ase = np.array([np.nan if a is None else a for a in found["ase"][:limit]], dtype=float)
    ref = np.array([np.nan if a is None else a for a in known["ase"][:limit]], dtype=float)
    if np.any(np.isnan(ase) != np.isnan(ref)):
        problems.append(f"a frame without an ASE at iteration "
                        f"{int(np.argmax(np.isnan(ase) != np.isnan(ref)))}")
    off = np.abs(ase - ref) > allowed.ase_atol + allowed.ase_rtol * np.abs(ref)
    if np.any(off):
        i = int(np.argmax(off))
        problems.append(f"ASE {ase[i]:.12g} px against {ref[i]:.12g} at iteration {i} "
                        f"(allowed {allowed.ase_atol:g} + {allowed.ase_rtol:g} x)")
    poses = np.asarray(found["pose_command"][:limit], dtype=float)
    known_poses = np.asarray(known["pose_command"][:limit], dtype=float)
    if poses.shape != known_poses.shape:
        problems.append(f"commanded poses of shape {poses.shape} against {known_poses.shape}")
    elif poses.size:
        gap = np.abs(poses - known_poses)
        if np.nanmax(gap) > allowed.pose_atol or np.any(np.isnan(poses) != np.isnan(known_poses)):
            i = int(np.nanargmax(np.nanmax(gap, axis=1)))
            problems.append(f"commanded pose off by {np.nanmax(gap):.3g} at iteration {i} "
                            f"(allowed {allowed.pose_atol:g})")
    return problems


def case_records(quick: bool = False, progress: bool = False, labels=None) -> dict:
    """{label: reference_record} of ``CASES`` run now (quick: the first; ``labels``: those
    only)."""
    from benchmarks.cluster import scenario_job

    cases = CASES[:1] if quick else [case for case in CASES
                                     if labels is None or case[0] in labels]
    jobs = {}
    for label, name, kinds, settings, seed, offset, faults in cases:
        scenario = default_scenario(name, *settings, **kinds)
        jobs[label] = scenario_job(scenario, seed, offset,
                                   faults=[Fault.parse(text) for text in faults])
    results = run_all(jobs, progress, "planar_regression")
    return {label: reference_record(result) for label, result in results.items()}


def load_reference() -> dict:
    """The committed reference: {made_by, reason, kernels: {kernel: {label: departure}},
    cases: {label: reference_record}}."""
    return json.loads(REFERENCE.read_text())


def write_reference(cases: dict, reason: str, kernels: dict) -> None:
    """The reference file: the reason, the cases one a line (a change shows as that
    case's line), and how runs under other BLAS kernels departed from them."""
    from diagrams.results import strict_json, write_atomically

    def lines(mapping):
        return ",\n".join(f"  {json.dumps(key)}: {json.dumps(strict_json(value), allow_nan=False)}"
                           for key, value in mapping.items())

    text = ('{\n "made_by": "python -m benchmarks.planar_reference",\n'
            f' "reason": {json.dumps(reason)},\n "kernels": {{\n{lines(kernels)}\n }},\n'
            f' "cases": {{\n{lines(cases)}\n }}\n}}\n')
    write_atomically(REFERENCE, lambda temporary: temporary.write_text(text))


def planar_regression(output: Path, quick: bool, progress: bool) -> dict:
    """The planar cases run now, against the reference."""
    del output
    reference = load_reference()["cases"] if REFERENCE.is_file() else {}
    cases = {}
    for label, found in case_records(quick, progress).items():
        known = reference.get(label)
        cases[label] = {"status": found["status"], "iterations": found["iterations"],
                        "final_ase": found["final_ase"], "marginal": tolerance(label).marginal,
                        "differences": None if known is None else
                        differences(found, known, tolerance(label))}
    return {"reference": REFERENCE.name, "cases": cases,
            "agree": sum(case["differences"] == [] for case in cases.values())}


def render_planar_regression(numbers: dict) -> list[tuple[str, str]]:
    def verdict(case):
        if case["differences"] is None:
            return "no reference"
        if case["differences"]:
            return "**different**: " + "; ".join(case["differences"])
        return "agrees (marginal)" if case["marginal"] else "agrees"

    rows = [[label, case["status"], case["iterations"], f"{case['final_ase']:.3g}",
             verdict(case)] for label, case in numbers["cases"].items()]
    marginal = "; ".join(f"*{label}*: {tolerance.why}" for label, tolerance in MARGINAL.items())
    return [
        ("title", "## Planar regression: planar results unchanged"),
        ("setup", f"{len(rows)} planar runs (every scene, method, termination rule, fault kind "
                  f"and sensor), each compared with `{numbers['reference']}`: the same "
                  "outcome, iteration counts and statuses up to termination, the ASE within "
                  f"{EXACT.ase_rtol:g} relative and the commanded poses within "
                  f"{EXACT.pose_atol:g} (m, rad) at every iteration (what other kernels "
                  "change: the table below); "
                  f"{numbers['agree']} of {len(rows)} agree. Marginal cases, whose outcome "
                  f"round-off decides: {marginal}."),
        ("table", table(["case", "status", "iterations", "final ASE px", "against the "
                         "reference"], rows))]


EXPERIMENTS = (Experiment("planar_regression", planar_regression, render_planar_regression),)
