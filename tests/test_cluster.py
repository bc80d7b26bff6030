"""Sweeps on Dask (benchmarks.cluster): the same rows as a serial run, failures as rows."""

import math

import numpy as np
import pytest

from benchmarks.cluster import run_cases, sweep_cluster
from benchmarks.target_sweep import run_sweep
from diagrams.overrides import Override
from diagrams.scenario import load_scenario

TIMES = ("wall_time_s", "servo_wall_time_s")


def test_a_failing_case_is_a_row_and_the_others_are_kept():
    with sweep_cluster(0):  # serial: the same contract as a cluster (the slow test)
        rows = run_cases(math.sqrt, [4.0, -1.0, 9.0])
    assert rows[0] == 2.0 and rows[2] == 3.0
    assert rows[1]["status"] == "error" and "math domain error" in rows[1]["error"]


def test_a_run_whose_simulation_failed_is_a_result_and_an_interrupt_is_not(monkeypatch):
    """A plant that failed mid-run is an outcome of the method under test (counted, not
    converged); a worker that failed has no result; Ctrl-C stops the sweep."""
    import diagrams.run
    from benchmarks.cluster import run_job, scenario_job
    from benchmarks.experiments.common import run_all

    def failing(cause):
        def run(*args, **kwargs):
            raise diagrams.run.RunInterrupted({"status": "error", "error": "RuntimeError: NaN",
                                               "converged": False}, cause)
        return run

    job = scenario_job(load_scenario("box"), 0, (0.01, 0.0, 0.0))
    monkeypatch.setattr(diagrams.run, "run", failing(RuntimeError("NaN")))
    assert run_job(job)["status"] == "error"
    with sweep_cluster(0):
        assert run_all({"a": job}, False, "test")["a"]["converged"] is False
    monkeypatch.setattr(diagrams.run, "run", failing(KeyboardInterrupt()))
    with sweep_cluster(0), pytest.raises(KeyboardInterrupt):
        run_all({"a": job, "b": job}, False, "test")
    with sweep_cluster(0), pytest.raises(RuntimeError, match="test / a"):
        run_all({"a": {"scenario": "not: a scenario"}}, False, "test")


def box_sweep():
    offsets = np.array([(0.02, 0.0, 0.05), (-0.02, 0.01, -0.05), (0.01, 0.02, 0.1)])
    return load_scenario("box", [Override.set("max_iterations=40")]), offsets


@pytest.mark.slow
def test_a_local_cluster_gives_the_serial_rows_and_reports_a_failed_worker():
    with sweep_cluster(0):
        serial = run_sweep(*box_sweep())
    with sweep_cluster(2):
        distributed = run_sweep(*box_sweep())
        failed = run_cases(math.sqrt, [4.0, -1.0])
    for a, b in zip(serial, distributed, strict=True):
        assert {k: v for k, v in a.items() if k not in TIMES} == \
            {k: v for k, v in b.items() if k not in TIMES}
    assert failed[0] == 2.0 and failed[1]["status"] == "error"
    assert "worker failed" in failed[1]["error"]


def _worker_state(_):
    import os

    import dask

    return os.getpid(), dask.config.get("distributed.worker.memory.pause")


@pytest.mark.slow
def test_our_workers_never_pause_and_are_fresh_after_each_sweep():
    """pydrake keeps every diagram with a Python LeafSystem alive (drake#23930), so a
    worker grows run after run: our workers never pause on memory (a paused worker with
    nothing to spill waited forever) and each sweep gets fresh ones."""
    with sweep_cluster(1):
        (first,) = run_cases(_worker_state, [0])
        (second,) = run_cases(_worker_state, [0])
    assert first[1] is False and second[1] is False
    assert first[0] != second[0]  # a new worker process


@pytest.mark.parametrize("argv, message", [
    (["--gain", "nan"], "finite"), (["--targets", "0"], "must be in [1, "),
    (["--contour-noise", "-1"], "--contour-noise"), (["--output", "/proc/1/x.json"], "--output"),
])
def test_target_sweep_bad_input_exits_2_with_one_line(capsys, argv, message):
    from benchmarks.target_sweep import main

    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
