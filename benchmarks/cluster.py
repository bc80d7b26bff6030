"""Sweeps on Dask: many independent runs on this machine's cores or on a cluster.

    with sweep_cluster(workers=2):            # a LocalCluster: N worker processes
        rows = run_cases(function, jobs)
    with sweep_cluster(scheduler="tcp://host:8786"):   # an existing cluster
        rows = run_cases(function, jobs)

A case is ``function(job)`` in a worker process (``dask.distributed``): every case
of a sweep is submitted at once and gathered in order; a progress bar counts the
finished cases; a case whose worker fails (an exception, a worker that died) becomes
a row ``{"status": "error", "error": ...}`` beside the others, never a lost sweep.
Inside ``sweep_cluster`` every ``run_cases`` uses the same client (the reproduction
holds one for all its experiments); outside, ``run_cases`` opens a LocalCluster of
``DEFAULT_WORKERS`` for the call. ``workers=0`` runs the cases here, one after the
other (the serial reference: results are the same for the same seeds).

Workers are plain processes with one thread each (the servo's matrices are tiny; the
BLAS threads are set by ``systems``, see its docstring). Starting a cluster on several
machines: docs/performance.md "Sweeps on Dask".
"""

from __future__ import annotations

import contextlib
import logging
import traceback

from tqdm import tqdm

DEFAULT_WORKERS = 2
_active: list = []  # the enclosing sweep_cluster blocks' clusters (innermost last)
#: Our workers' memory policy. pydrake never frees a diagram that holds a Python
#: LeafSystem (drake#23930: their callbacks form reference cycles through C++), so a worker
#: grows by each run's diagram (measured: 2 MB per projected box run, 11 MB per rendered
#: one). Dask's default pauses a worker at 80 % of its limit, and a paused worker with
#: nothing to spill waits forever (a reproduction hung so, both workers paused at 9.4 GB):
#: no pausing or spilling; a worker past 90 % is restarted by its nanny and its case
#: retried; and ``run_cases`` gives our sweeps a fresh LocalCluster each (restarting the
#: workers in place instead, ``Client.restart``, left none running after six or seven
#: restarts here: they never came back, and a reproduction ended on the timeout).
WORKER_MEMORY = {"distributed.worker.memory.target": False,
                 "distributed.worker.memory.spill": False,
                 "distributed.worker.memory.pause": False,
                 "distributed.worker.memory.terminate": 0.9}


def worker_memory_limit(workers: int) -> int:
    """Bytes per worker: 80 % of this machine's memory shared among them."""
    import psutil

    return int(0.8 * psutil.virtual_memory().total / max(workers, 1))


class _Cluster:
    """A sweep block's Dask client: at ``scheduler`` (someone else's cluster), or on a
    LocalCluster of ``workers`` processes this module starts and, after each sweep,
    replaces (``renew``: what the cases' diagrams leaked goes with the old processes)."""

    def __init__(self, workers: int, scheduler: str | None):
        self.workers, self.owned, self.cluster = workers, scheduler is None, None
        if scheduler is None:
            self._start()
            return
        from dask.distributed import Client

        try:
            self.client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as error:
            raise ValueError(f"--scheduler {scheduler}: no Dask scheduler there "
                             f"({' '.join(str(error).split())})") from None

    def _start(self) -> None:
        from dask.distributed import Client, LocalCluster

        self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                    processes=True, dashboard_address=None,
                                    silence_logs=logging.ERROR,
                                    memory_limit=worker_memory_limit(self.workers))
        self.client = Client(self.cluster)

    def renew(self) -> None:
        """Fresh worker processes for the next sweep (ours only)."""
        if self.owned:
            self.close()
            self._start()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


@contextlib.contextmanager
def sweep_cluster(workers: int | None = DEFAULT_WORKERS, scheduler: str | None = None):
    """A Dask cluster for the sweeps inside this block: a LocalCluster of ``workers``
    processes (fresh ones for each sweep), or the cluster at ``scheduler``; ``workers`` 0
    (and no scheduler): the cases run here, serially. Yields the client of the first
    sweep (None when serial)."""
    if scheduler is None and not workers:
        _active.append(None)
        try:
            yield None
        finally:
            _active.pop()
        return
    import dask
    import dask.distributed  # noqa: F401  (its config defaults, before the block's settings)

    if scheduler is None and workers < 0:
        raise ValueError(f"--workers must be >= 0, got {workers}")
    # For the block's life: the nannies start (and restart) workers with it.
    with dask.config.set(WORKER_MEMORY):
        cluster = _Cluster(workers, scheduler)
        _active.append(cluster)
        try:
            yield cluster.client
        finally:
            _active.pop()
            cluster.close()


def add_cluster_arguments(parser) -> None:
    """``--workers N`` and ``--scheduler ADDRESS``, for ``sweep_cluster``."""
    from diagrams.cli import count

    parser.add_argument("--workers", type=count(0), default=DEFAULT_WORKERS,
                        help="Dask LocalCluster worker processes (default 2; 0: serial, "
                             "in this process)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="an existing Dask cluster's scheduler (tcp://host:8786) "
                             "instead of a LocalCluster (docs/performance.md, Sweeps on Dask)")


def scenario_job(scenario, seed: int, target_offset=None, **options) -> dict:
    """A ``diagrams.run.run`` case for ``run_cases(run_job, ...)``: the scenario as its
    typed YAML (Drake's config objects do not pickle), the seed, the target offset and
    ``run``'s keyword arguments."""
    from pydrake.common.yaml import yaml_dump_typed

    return {"scenario": yaml_dump_typed(scenario), "name": scenario.name, "seed": seed,
            "target_offset": None if target_offset is None else list(target_offset),
            "options": options}


def run_job(job: dict) -> dict:
    """The result of one ``scenario_job`` (in a worker); a run whose simulation failed
    (e.g. the plant's solver, after a step the object could not follow) is its result so
    far, status ``error``: an outcome of the run, not of the worker. Ctrl-C (or a signal)
    stops the sweep."""
    from pydrake.common.yaml import yaml_load_typed

    from diagrams.run import RunInterrupted, run
    from diagrams.scenario import Scenario

    scenario = yaml_load_typed(schema=Scenario, data=job["scenario"])
    scenario.name = job["name"]
    try:
        return run(scenario, job["seed"], job["target_offset"], **job["options"])
    except RunInterrupted as stop:
        if isinstance(stop.cause, KeyboardInterrupt):
            raise stop.cause from None
        return stop.result


def _error_row(job, error: str) -> dict:
    """A case whose worker failed (it has no result)."""
    return {"status": "error", "error": error, "job": repr(job), "worker_failed": True}


def run_cases(function, jobs: list, progress: bool = False, desc: str = "cases") -> list:
    """``[function(job) for job in jobs]`` on the sweep's cluster, in order; a case that
    fails is an error row. ``function`` must be importable by the workers (a module-level
    function)."""
    if not _active:
        with sweep_cluster():
            return run_cases(function, jobs, progress, desc)
    cluster = _active[-1]
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress)
    try:
        if cluster is None:
            rows = []
            for job in jobs:
                try:
                    rows.append(function(job))
                except Exception as error:  # a failing case is a row, not a lost sweep
                    rows.append(_error_row(job, f"{type(error).__name__}: {error}"))
                bar.update(1)
            return rows
        from dask.distributed import as_completed

        futures = cluster.client.map(function, jobs, pure=False)
        for _ in as_completed(futures, raise_errors=False):
            bar.update(1)
        rows = []
        for job, future in zip(jobs, futures, strict=True):
            if future.status == "finished":
                rows.append(future.result())
            else:
                error = future.exception()
                text = "".join(traceback.format_exception_only(type(error), error)).strip()
                rows.append(_error_row(job, f"worker failed: {text}"))
        cluster.renew()
        return rows
    finally:
        bar.close()
