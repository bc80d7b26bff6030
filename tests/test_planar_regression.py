"""The spatial servo changes no planar result: planar runs digested as
``benchmarks.experiments.regression`` does, against the digests of the code before it
(``docs/results/planar_reference.json``)."""

import json

import pytest

from benchmarks.cluster import sweep_cluster
from benchmarks.experiments import regression


@pytest.mark.parametrize("labels", [
    ("box", "l_shape", "box, frozen camera"),
    pytest.param(tuple(case[0] for case in regression.CASES), marks=pytest.mark.slow)])
def test_planar_runs_are_bit_for_bit_those_of_the_code_before_the_spatial_servo(labels):
    reference = json.loads(regression.REFERENCE.read_text())
    with sweep_cluster(workers=0):
        found = regression.case_digests(labels=labels)
    assert set(found) == set(labels)
    for label, case in found.items():
        assert case["digest"] == reference[label]["digest"], label


def test_a_changed_result_changes_its_digest():
    result = {"status": "converged", "ase": [1.0, 0.5], "wall_time_s": 3.0, "params": {}}
    same = dict(result, wall_time_s=9.0, params={"servo": {"motion_dimension": 3}})
    assert regression.digest(result) == regression.digest(same)
    assert regression.digest(result) != regression.digest(dict(result, ase=[1.0, 0.5 + 1e-15]))
