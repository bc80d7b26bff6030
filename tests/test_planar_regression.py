"""Planar results unchanged: planar runs compared with the committed reference runs
(``docs/results/planar_reference.json``) by what they do, within stated tolerances, not by
the digits of their floats (``benchmarks.experiments.regression``)."""

import copy

import pytest

from benchmarks.cluster import sweep_cluster
from benchmarks.experiments import regression


@pytest.mark.parametrize("labels", [
    ("box", "l_shape", "box, frozen camera"),
    pytest.param(tuple(case[0] for case in regression.CASES), marks=pytest.mark.slow)])
def test_planar_runs_repeat_their_reference(labels):
    reference = regression.load_reference()["cases"]
    with sweep_cluster(workers=0):
        found = regression.case_records(labels=labels)
    assert set(found) == set(labels)
    for label, record in found.items():
        assert regression.differences(record, reference[label],
                                      regression.tolerance(label)) == [], label


@pytest.fixture
def record():
    return {"status": "converged", "iterations": 3, "termination_iteration": 2,
            "final_ase": 0.5, "ase": [4.0, 2.0, 0.5, 0.5],
            "servo_status": ["initialising", "servoing", "converged", "holding"],
            "pose_command": [[0.0, 0.0, 0.0], [0.01, 0.0, 0.1], [0.02, 0.0, 0.1],
                             [0.02, 0.0, 0.1]]}


def test_round_off_passes_and_a_change_of_behaviour_fails(record):
    exact = regression.EXACT
    same = copy.deepcopy(record)
    same["ase"][1] *= 1 + 1e-12  # another BLAS kernel's last digits
    same["pose_command"][2][0] += 1e-13
    same["servo_status"][3] = "converged"  # after termination: the gate's rest, not compared
    assert regression.differences(same, record, exact) == []
    for change, expected in (
            (lambda r: r["ase"].__setitem__(2, 0.5001), "ASE"),
            (lambda r: r["pose_command"][1].__setitem__(2, 0.1001), "commanded pose"),
            (lambda r: r.update(status="stalled"), "status"),
            (lambda r: r.update(iterations=4), "iterations"),
            (lambda r: r["servo_status"].__setitem__(1, "motion_limited"), "iteration 1"),
            (lambda r: r["ase"].__setitem__(1, None), "without an ASE")):
        changed = copy.deepcopy(record)
        change(changed)
        (problem, *_) = regression.differences(changed, record, exact)
        assert expected in problem


def test_a_marginal_case_is_compared_on_its_prefix_and_may_end_either_way(record):
    marginal = regression.Tolerance(compared=2, outcomes=("converged", "max_iterations"),
                                    why="test")
    late = copy.deepcopy(record)
    late.update(status="max_iterations", iterations=4, termination_iteration=None)
    late["ase"][2:] = [0.7, 0.6]
    assert regression.differences(late, record, marginal) == []
    assert regression.differences(late, record, regression.EXACT) != []
    early = copy.deepcopy(late)
    early["ase"][1] = 2.5
    assert "ASE" in regression.differences(early, record, marginal)[0]
    assert "not one of" in regression.differences(dict(late, status="lost"), record,
                                                  marginal)[0]


def test_every_marginal_case_is_a_case_and_says_why():
    labels = {case[0] for case in regression.CASES}
    for label, allowed in regression.MARGINAL.items():
        assert label in labels and allowed.marginal and len(allowed.why) > 40
