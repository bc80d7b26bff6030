"""Faults (beyond the paper): every injected camera fault on the box and the cable, under
both termination rules and both step policies, judged by one rule: never ``converged``
unless the final ASE is below the threshold and, for a rigid object, the pose within 3x
the clean run's error (a nudged camera moves the image-space target: judged in the image).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks.cluster import scenario_job
from benchmarks.experiments.common import Experiment, default_scenario, px, run_all, table
from systems.fault_injector import Fault

#: (scene, scenario, robot, target offset, rigid)
SCENES = (("box", "box", "gantry", (0.05, 0.03, 0.2), True),
          ("cable", "cable", "gantry", (-0.08, 0.04, 0.5), False))
#: (rule label, settings): the robust loop, and the paper's rule without recovery.
RULES = (("robust", ()), ("paper's rule", ("servo.termination=paper", "servo.recoveries=0")))
POLICIES = ("adaptive", "constant")
#: Faults at a fixed frame, and those placed at a fraction of the clean run's servoing.
FAULTS = ("nan:0.1", "nan-points:3", "garbage:0.05", "repeat:0.3", "stale:2", "reverse",
          "nan:0.1 garbage:0.05")
TIMED = (("freeze", 0.3), ("freeze", 0.6), ("freeze", 0.9), ("lose", 0.6), ("nudge:20", 0.6))


def _pose_error(result) -> tuple[float, float]:
    error = np.asarray(result["final_pose_error"], dtype=float)
    return float(np.hypot(error[0], error[1])), float(abs(error[2]))


def judge(result: dict, clean: dict, rigid: bool, fault: str) -> bool:
    """The rule: converged only below the threshold, and (rigid objects, the camera not
    moved) within 3x the clean run's pose error (each of position and rotation, with a
    floor of 1 mm / 10 mrad)."""
    if not result["converged"]:
        return True
    if result["final_ase"] is None or result["final_ase"] >= 1.0:
        return False
    if not rigid or "nudge" in fault:
        return True
    (xy, theta), (clean_xy, clean_theta) = _pose_error(result), _pose_error(clean)
    return xy <= 3 * max(clean_xy, 1e-3) and theta <= 3 * max(clean_theta, 1e-2)


def fault_matrix(output: Path, quick: bool, progress: bool) -> dict:
    """Every fault, rule and policy on each scene (``quick``: the box only), seed 0."""
    del output
    scenes = SCENES[:1] if quick else SCENES
    cells = [(scene, rule, policy) for scene in scenes for rule in RULES for policy in POLICIES]

    def scenario_of(scene, rule, policy):
        _, name, robot, _, _ = scene
        return default_scenario(name, *rule[1], f"servo.step_policy={policy}", robot=robot)

    clean = run_all({f"{scene[0]}|{rule[0]}|{policy}": scenario_job(
        scenario_of(scene, rule, policy), 0, scene[3]) for scene, rule, policy in cells},
        progress, "fault_matrix clean")
    jobs, cases = {}, {}
    for scene, rule, policy in cells:
        key = f"{scene[0]}|{rule[0]}|{policy}"
        servoing = clean[key]["iterations"] - clean[key]["init_iterations"]
        timed = {f"{kind} at {100 * fraction:.0f} %":
                 f"{kind}@{clean[key]['init_iterations'] + int(fraction * servoing)}"
                 for kind, fraction in TIMED}
        for case, fault in (*((fault, fault) for fault in FAULTS), *timed.items()):
            label = f"{key}|{case}"
            faults = [Fault.parse(text) for text in fault.split()]
            jobs[label] = scenario_job(scenario_of(scene, rule, policy), 0, scene[3],
                                       faults=faults)
            cases[label] = (scene, rule[0], policy, case, fault, key)
    results = run_all(jobs, progress, "fault_matrix")
    rows = []
    for label, result in results.items():
        scene, rule, policy, case, fault, key = cases[label]
        xy, theta = _pose_error(result)
        rows.append({"scene": scene[0], "rule": rule, "policy": policy, "case": case,
                     "fault": fault,
                     "status": result["status"], "converged": result["converged"],
                     "iterations": result["iterations"], "final_ase": result["final_ase"],
                     "position_error_mm": 1e3 * xy, "rotation_error_mrad": 1e3 * theta,
                     "frames": result["frames"],
                     "judged_truthful": judge(result, clean[key], scene[4], fault)})
    return {"clean": {key: {"status": result["status"], "iterations": result["iterations"],
                            "final_ase": result["final_ase"],
                            "position_error_mm": 1e3 * _pose_error(result)[0]}
                      for key, result in clean.items()},
            "rows": rows,
            "truthful": sum(row["judged_truthful"] for row in rows), "runs": len(rows)}


def _cell(row: dict) -> str:
    return (f"{row['status']}, {row['iterations']} its, {px(row['final_ase'], 2)} px, "
            f"{row['position_error_mm']:.0f} mm" + ("" if row["judged_truthful"] else " **!**"))


def render_fault_matrix(numbers: dict) -> list[tuple[str, str]]:
    parts = [("title", "## Faults (beyond the paper)"),
             ("setup", "Seed 0, the gantry, the projected sensor, the default profile but for "
                       "the rule and the step policy of each column; the paper's rule runs "
                       "without recovery. A timed fault (freeze, lose, nudge) starts at a "
                       "fraction of the clean run's servoing (30 / 60 / 90 %, at the frame "
                       "its name gives). Each cell: status, iterations, final ASE, final "
                       "position error; **!** marks a run the rule judges untruthful "
                       "(converged at or above 1 px, or a rigid object beyond 3x the clean "
                       "run's pose error).")]
    columns = [(rule, policy) for rule, _ in RULES for policy in POLICIES]
    for scene in dict.fromkeys(row["scene"] for row in numbers["rows"]):
        rows = [row for row in numbers["rows"] if row["scene"] == scene]
        clean = ["clean", *(
            f"{c['status']}, {c['iterations']} its, {px(c['final_ase'], 2)} px, "
            f"{c['position_error_mm']:.0f} mm"
            for c in (numbers["clean"][f"{scene}|{rule}|{policy}"] for rule, policy in columns))]
        body, seen = [clean], {}
        for row in rows:
            seen.setdefault(row["case"], {})[(row["rule"], row["policy"])] = row
        for fault, by_column in seen.items():
            body.append([fault, *(_cell(by_column[column]) if column in by_column else "-"
                                  for column in columns)])
        parts.append((f"table_{scene}", f"{scene}:\n\n" + table(
            ["fault", *(f"{rule}, {policy}" for rule, policy in columns)], body)))
    parts.append(("verdict", f"{numbers['truthful']} of {numbers['runs']} runs judged "
                             "truthful."))
    return parts


EXPERIMENTS = (Experiment("fault_matrix", fault_matrix, render_fault_matrix),)
