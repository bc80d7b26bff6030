"""What the experiments share: the paper's loop, the report's pieces, the plots."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks.cluster import run_cases, run_job
from diagrams.overrides import Override
from diagrams.scenario import load_scenario

#: The paper's loop: its termination rule on every frame, no recovery after a stall
#: (the defaults, ``termination: robust`` and ``recoveries``, are beyond the paper).
PAPER_LOOP = ("servo.termination=paper", "servo.recoveries=0")
#: A workspace the gantry can reach (wider than the arm's default box).
GANTRY_WORKSPACE = ("workspace.lower=[-1.0, -1.0, -7.0]", "workspace.upper=[1.0, 1.0, 7.0]")


@dataclass
class ExperimentOutput:
    markdown: str
    numbers: dict


def paper_scenario(name: str, *settings: str, **kinds):
    """``load_scenario`` with the paper's loop (``PAPER_LOOP``) and ``settings``
    (``KEY.PATH=VALUE``, as ``--set`` takes them) laid over it; ``kinds``: robot, sensor,
    method."""
    overrides = [Override.set(text) for text in (*PAPER_LOOP, *settings)]
    return load_scenario(name, overrides, **kinds)


def run_all(jobs: dict, progress: bool, desc: str) -> dict:
    """{label: result} of ``scenario_job``s on the reproduction's Dask cluster; a case
    whose worker failed stops the experiment with its message (its numbers would be
    missing from the report)."""
    results = run_cases(run_job, list(jobs.values()), progress, desc)
    for label, result in zip(jobs, results, strict=True):
        if result.get("status") == "error":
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


def compare_methods(title: str, runs: dict, path: Path, note: str) -> tuple[str, dict]:
    """Markdown table + ASE figure for runs {label: result.json dict}."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    rows, numbers = [], {}
    for label, result in runs.items():
        ax.semilogy(result["ase"], label=label, lw=1)
        numbers[label] = {key: result[key] for key in ("status", "iterations", "final_ase",
                                                        "final_pose_error")}
        rows.append(f"| {label} | {result['status']} | {result['iterations']} | "
                    f"{px(result['ase'][0], 2)} | {px(result['final_ase'])} |")
    ax.axhline(1.0, ls="--", c="k", lw=0.8)
    ax.set_xlabel("iteration")
    ax.set_ylabel("ASE (px)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    markdown = "\n".join([f"## {title}", "", note, "",
                           "| run | status | iterations | ASE_0 | final ASE |",
                           "|---|---|---|---|---|", *rows, "", f"![ASE]({path.name})", ""])
    return markdown, numbers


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
