"""What the experiments share: the paper's loop, the report's pieces, the plots."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks.cluster import run_cases, run_job
from diagrams.overrides import Override
from diagrams.scenario import load_scenario

#: The two readings of the paper's "we also normalize the computed control action and
#: then multiply by the same gain factor 0.01" (Sect. 5): for every method compared
#: (``normalized``, the paper profile's) or for the baselines only (``proportional``, our
#: law as eqs. one-step-ctrl / one-step-ctrl-inv write it). Servo experiments run both.
READINGS = ("normalized", "proportional")
#: A workspace the gantry can reach (wider than the arm's default box).
GANTRY_WORKSPACE = ("workspace.lower=[-1.0, -1.0, -7.0]", "workspace.upper=[1.0, 1.0, 7.0]")


@dataclass(frozen=True)
class Experiment:
    """One experiment of the reproduction: ``run(output, quick, progress)`` measures and
    returns its numbers (figures go to ``output``); ``render(numbers)`` turns them into
    the report's section, as (part name, markdown) pairs: the report, the docs and the
    test that keeps them equal all render from the numbers in results.json."""

    name: str
    run: Callable[..., dict]
    render: Callable[[dict], list[tuple[str, str]]]


def paper_scenario(name: str, *settings: str, control: str | None = None, **kinds):
    """``load_scenario`` with the paper profile (``diagrams.profiles``), the reading
    ``control`` of its normalisation (None: the profile's) and ``settings``
    (``KEY.PATH=VALUE``, as ``--set`` takes them) laid over it; ``kinds``: robot, sensor,
    method."""
    texts = ("profile=paper", *(() if control is None else (f"servo.control={control}",)),
             *settings)
    return load_scenario(name, [Override.set(text) for text in texts], **kinds)


def default_scenario(name: str, *settings: str, **kinds):
    """``load_scenario`` with our default profile and ``settings``."""
    return load_scenario(name, [Override.set(text) for text in settings], **kinds)


#: Seeds (of the initial random motions) a claim of the paper's is judged over: one run
#: decides nothing (the reproduction's single runs flipped with the machine's round-off).
CLAIM_SEEDS = tuple(range(20))
#: Two costs (iterations, prediction errors) differing on average by less than this
#: fraction of their mean, over paired seeds, are a tie.
CLAIM_MARGIN = 0.10


def paired_verdict(a, b, margin: float = CLAIM_MARGIN) -> dict:
    """Whether costs ``a`` are lower than ``b``, paired by seed: the mean over seeds of
    the relative difference (b - a) / ((a + b) / 2); ``lower`` when it is above
    ``margin``, ``higher`` when below -``margin``, else ``tie``. ``decided`` says the mean
    is more than two standard errors from the nearest bound (another set of runs, e.g. on
    another machine, would most likely say the same)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0 or not (
            np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(a >= 0)
            and np.all(b >= 0)):
        raise ValueError("paired costs must be two equally long, non-empty lists of finite "
                         "non-negative numbers")
    scale = (a + b) / 2
    relative = np.divide(b - a, scale, out=np.zeros_like(scale), where=scale > 0)
    mean = float(relative.mean())
    error = float(relative.std(ddof=1) / np.sqrt(relative.size)) if relative.size > 1 \
        else np.inf
    verdict = "lower" if mean > margin else "higher" if mean < -margin else "tie"
    return {"verdict": verdict, "mean": mean, "standard_error": error,
            "decided": bool(min(abs(mean - margin), abs(mean + margin)) > 2 * error),
            "seeds": int(relative.size)}


def claim_text(judged: list[dict], holds: str) -> str:
    """A claim made of comparisons (``paired_verdict``s) that must all say ``holds``
    (``lower`` or ``higher``): ``reproduced`` when they do, ``not reproduced`` when one says
    the opposite, else a tie; ``undecided`` (whichever way it leans: a verdict that could
    go either way on other runs is not given one) unless the comparisons that decide it are
    each more than two standard errors from the margin."""
    opposite = {"lower": "higher", "higher": "lower"}[holds]
    against = [j for j in judged if j["verdict"] == opposite]
    if any(j["decided"] for j in against):
        return "not reproduced"
    if against:
        text, deciding = "not reproduced", against
    elif all(j["verdict"] == holds for j in judged):
        text, deciding = "reproduced", judged
    else:
        text, deciding = f"tie (within {CLAIM_MARGIN:.0%})", judged
    return text if all(j["decided"] for j in deciding) else UNDECIDED


#: A claim's verdict when the seeds do not decide it.
UNDECIDED = "undecided (within two standard errors of the margin)"


def table(header: list[str], rows: list[list]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def count_fmt(value, digits: int = 0) -> str:
    """A number for a table: "-" when there is none (NaN or None)."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}"


def success_text(cell: dict) -> str:
    """A sweep cell's successes of its runs and how the others ended ("18/20 (2 stalled)";
    runs that converged above 1 px are counted apart)."""
    failed = {status: n for status, n in cell["statuses"].items() if status != "converged"}
    converged_above = cell["statuses"].get("converged", 0) - cell["successes"]
    parts = [f"{n} {status}" for status, n in failed.items()]
    if converged_above:
        parts.append(f"{converged_above} converged above 1 px")
    return f"{cell['successes']}/{cell['runs']}" + (f" ({', '.join(parts)})" if parts else "")


def run_all(jobs: dict, progress: bool, desc: str) -> dict:
    """{label: result} of ``scenario_job``s on the reproduction's Dask cluster; a case
    whose worker failed stops the experiment with its message (its numbers would be
    missing from the report); a run whose simulation failed is a result (status
    ``error``, not converged)."""
    results = run_cases(run_job, list(jobs.values()), progress, desc)
    for label, result in zip(jobs, results, strict=True):
        if result.get("worker_failed"):
            raise RuntimeError(f"{desc} / {label}: {result['error']}")
    return dict(zip(jobs, results, strict=True))


def px(value, digits: int = 3) -> str:
    """An ASE for a table: "-" when there is none (no usable frame)."""
    return "-" if value is None else f"{value:.{digits}f}"


def pyplot():
    """matplotlib's pyplot on the Agg backend (no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_shapes(windows, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, len(windows), figsize=(3 * len(windows), 3), squeeze=False)
    for ax, (initial, window) in zip(axes[0], windows, strict=True):
        for column in window.T:
            ax.plot(*column.reshape(-1, 2).T, "k--", lw=0.6)
        ax.plot(*initial.reshape(-1, 2).T, "r-", lw=1.5)
        ax.invert_yaxis()
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_predictions(truth, predictions, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    for row in range(3):
        axes[row, 0].plot(truth[:, row], "r--", label="ground truth")
        axes[row, 0].plot(predictions["receding horizon"][:, row], "b", lw=0.8,
                          label="receding horizon")
        axes[row, 1].plot(truth[:, row], "r--", label="ground truth")
        for name, p in predictions.items():
            if name.startswith("Broyden"):
                axes[row, 1].plot(p[:, row], lw=0.8, label=name)
        axes[row, 0].set_ylabel(f"s{row + 1} (px)")
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].legend(fontsize=7)
    axes[2, 0].set_xlabel("iteration")
    axes[2, 1].set_xlabel("iteration")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_summary(result: dict) -> dict:
    """What the report keeps of one run's result.json."""
    return {"status": result["status"], "converged": result["converged"],
            "iterations": result["iterations"], "initial_ase": result["ase"][0],
            "final_ase": result["final_ase"], "final_pose_error": result["final_pose_error"],
            "final_shape_error_mm": result["final_shape_error_mm"]}


def plot_runs(runs: dict, path: Path) -> None:
    """ASE per iteration of runs {label: result.json dict}, log scale, the 1 px line."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for label, result in runs.items():
        ax.semilogy([np.nan if a is None else a for a in result["ase"]], label=label, lw=1)
    ax.axhline(1.0, ls="--", c="k", lw=0.8)
    ax.set_xlabel("iteration")
    ax.set_ylabel("ASE (px)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def runs_table(runs: dict) -> str:
    """The table of run summaries {label: run_summary}."""
    return table(["run", "status", "iterations", "ASE_0", "final ASE"],
                 [[label, run["status"], run["iterations"], px(run["initial_ase"], 2),
                   px(run["final_ase"])] for label, run in runs.items()])


def plot_terminated(runs: dict, path: Path) -> None:
    """ASE per run as the paper's figures: blue before termination, red after."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(4 * len(runs), 3), squeeze=False)
    for ax, (label, result) in zip(axes[0], runs.items(), strict=True):
        ase, end = np.asarray(result["ase"]), result["iterations"]
        ax.plot(np.arange(end), ase[:end], color="tab:blue")
        ax.plot(np.arange(end - 1, len(ase)), ase[end - 1:], color="tab:red")
        ax.axhline(1.0, ls="--", c="k", lw=0.8)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("iteration")
    axes[0][0].set_ylabel("ASE (px)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
