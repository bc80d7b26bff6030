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
_active: list = []  # the clients of the enclosing sweep_cluster blocks (innermost last)
_owned: set = set()  # ids of the clients whose LocalCluster this module started
#: Our workers' memory policy. pydrake never frees a diagram that holds a Python
#: LeafSystem (drake#23930: their callbacks form reference cycles through C++), so a worker
#: grows by each run's diagram (measured: 2 MB per projected box run, 11 MB per rendered
#: one). Dask's default pauses a worker at 80 % of its limit, and a paused worker with
#: nothing to spill waits forever (a reproduction hung so, both workers paused at 9.4 GB):
#: no pausing or spilling; a worker past 90 % is restarted by its nanny and its case
#: retried; and ``run_cases`` restarts our workers after each sweep.
WORKER_MEMORY = {"distributed.worker.memory.target": False,
                 "distributed.worker.memory.spill": False,
                 "distributed.worker.memory.pause": False,
                 "distributed.worker.memory.terminate": 0.9}


def worker_memory_limit(workers: int) -> int:
    """Bytes per worker: 80 % of this machine's memory shared among them."""
    import psutil

    return int(0.8 * psutil.virtual_memory().total / max(workers, 1))


@contextlib.contextmanager
def sweep_cluster(workers: int | None = DEFAULT_WORKERS, scheduler: str | None = None):
    """A Dask client for the sweeps inside this block: a LocalCluster of ``workers``
    processes, or the cluster at ``scheduler``; ``workers`` 0 (and no scheduler): the
    cases run here, serially. Yields the client (None when serial)."""
    if scheduler is None and not workers:
        _active.append(None)
        try:
            yield None
        finally:
            _active.pop()
        return
    import dask
    from dask.distributed import Client, LocalCluster

    with contextlib.ExitStack() as stack:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as error:
                raise ValueError(f"--scheduler {scheduler}: no Dask scheduler there "
                                 f"({' '.join(str(error).split())})") from None
        else:
            if workers < 0:
                raise ValueError(f"--workers must be >= 0, got {workers}")
            # For the cluster's life: its nannies start (and restart) workers with it.
            stack.enter_context(dask.config.set(WORKER_MEMORY))
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR,
                memory_limit=worker_memory_limit(workers)))
            client = Client(cluster)
            _owned.add(id(client))
        _active.append(client)
        try:
            yield client
        finally:
            _active.pop()
            _owned.discard(id(client))
            client.close()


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
    """The result of one ``scenario_job`` (in a worker)."""
    from pydrake.common.yaml import yaml_load_typed

    from diagrams.run import run
    from diagrams.scenario import Scenario

    scenario = yaml_load_typed(schema=Scenario, data=job["scenario"])
    scenario.name = job["name"]
    return run(scenario, job["seed"], job["target_offset"], **job["options"])


def _error_row(job, error: str) -> dict:
    return {"status": "error", "error": error, "job": repr(job)}


#: s a restarted worker may take to come back (a busy 2-core machine: measured > 120 s,
#: Dask's default wait, while other processes shared the cores).
RESTART_TIMEOUT = 900.0


def restart_workers(client) -> None:
    """Restart ``client``'s workers and wait for as many to come back (up to
    ``RESTART_TIMEOUT``): Dask's own wait inside ``restart`` gives up after 120 s, which
    ended a reproduction on a loaded machine."""
    workers = len(client.scheduler_info()["workers"])
    client.restart(wait_for_workers=False)
    client.wait_for_workers(workers, timeout=RESTART_TIMEOUT)


def run_cases(function, jobs: list, progress: bool = False, desc: str = "cases") -> list:
    """``[function(job) for job in jobs]`` on the sweep's cluster, in order; a case that
    fails is an error row. ``function`` must be importable by the workers (a module-level
    function)."""
    if not _active:
        with sweep_cluster():
            return run_cases(function, jobs, progress, desc)
    client = _active[-1]
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress)
    try:
        if client is None:
            rows = []
            for job in jobs:
                try:
                    rows.append(function(job))
                except Exception as error:  # a failing case is a row, not a lost sweep
                    rows.append(_error_row(job, f"{type(error).__name__}: {error}"))
                bar.update(1)
            return rows
        from dask.distributed import as_completed

        futures = client.map(function, jobs, pure=False)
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
        if id(client) in _owned:  # what the cases' diagrams leaked goes with the workers
            restart_workers(client)
        return rows
    finally:
        bar.close()
