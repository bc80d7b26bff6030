"""Reproduce the paper's experiments (Sect. 5) and write a report.

    python -m benchmarks.reproduce [NAME ...] --output DIR [--quick]

Writes ``DIR/report.md`` (tables and figures), ``DIR/*.png`` and
``DIR/results.json`` (every number). Experiments implemented so far:

* ``explained_variance_small``: the paper's Table "Explained variance ... small
  motion" and Fig. test_k: six distinct initial cable shapes; around each, M = 10
  random motions of the held tip (translations +-5 % of the cable length, rotations
  +-5 deg); PCA of the 10 contours; Upsilon(k) for k = 1, 2, 3.
* ``rigid_feature_correlation``: the paper's Table "Correlation": correlation of
  the PCA features of 10 randomly moved box contours with the box pose.

``--quick`` runs a reduced version (for the test suite): fewer shapes and motions.
"""

import contextlib
import copy
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.cluster import (
    add_cluster_arguments,
    run_cases,
    run_job,
    scenario_job,
    sweep_cluster,
)
from diagrams.cli import OneLineErrorParser
from diagrams.run import run
from diagrams.scenario import load_scenario
from diagrams.station import OpenLoop, make_station, record_contour_at
from systems.interaction_matrix_estimator import broyden_update, estimate_interaction_matrix
from systems.pca_feature import explained_variance, pca_subspace, project

#: Six distinct initial cable shapes: (left tip heading, initial curvature 1/m).
CABLE_SHAPES = ((1.22, 4.0), (1.4, 4.5), (1.6, 3.5), (1.1, 5.0), (2.0, 4.0), (1.8, 5.0))
PAPER_SMALL_MOTION = {  # Table "Explained variance for the 6 trials with small motion"
    1: (0.727, 0.795, 0.871, 0.847, 0.847, 0.705),
    2: (0.992, 0.995, 0.996, 0.997, 0.997, 0.994),
    3: (0.999, 0.999, 0.999, 0.999, 0.999, 0.999),
}


#: The paper's loop: its termination rule on every frame, no recovery after a stall
#: (the defaults, ``termination: robust`` and ``recoveries``, are beyond the paper).
PAPER_LOOP = {"termination": "paper", "recoveries": 0}


def _run_all(jobs: dict, progress: bool, desc: str) -> dict:
    """{label: result} of ``scenario_job``s on the reproduction's Dask cluster; a case
    whose worker failed stops the experiment with its message (its numbers would be
    missing from the report)."""
    results = run_cases(run_job, list(jobs.values()), progress, desc)
    for label, result in zip(jobs, results, strict=True):
        if result.get("status") == "error":
            raise RuntimeError(f"{desc} / {label}: {result['error']}")
    return dict(zip(jobs, results, strict=True))


def _px(value, digits: int = 3) -> str:
    """An ASE for a table: "-" when there is none (no usable frame)."""
    return "-" if value is None else f"{value:.{digits}f}"


def paper_scenario(*args, **kwargs):
    """``load_scenario`` with the paper's loop (``PAPER_LOOP``)."""
    scenario = load_scenario(*args, **kwargs)
    for name, value in PAPER_LOOP.items():
        setattr(scenario.servo, name, value)
    return scenario


@dataclass
class ExperimentOutput:
    markdown: str
    numbers: dict


def cable_contours_around(heading: float, curvature: float, motions: np.ndarray,
                          settle: float = 0.3, ramp_steps: int = 1
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Contours (2K x m) of the cable after each motion (m x 3, relative to the initial
    gripper pose), held by the gantry, seen by the projected sensor; and the initial one.
    With ``ramp_steps`` > 1 the gripper goes to each pose through that many equally
    spaced commands, ``settle`` / 2 apart in total, then settles for ``settle``, so that
    large motions stay quasi-static."""
    scenario = paper_scenario("cable", robot="gantry")
    scenario.object.left_tip[2] = heading
    scenario.object.initial_curvature = curvature
    # The gantry reaches further than the arm's default workspace box.
    scenario.workspace.lower, scenario.workspace.upper = [-1.0, -1.0, -7.0], [1.0, 1.0, 7.0]
    loop = OpenLoop(make_station(scenario))
    r0 = scenario.initial_pose_array()
    initial = loop.read("contour")
    contours = []
    for motion in motions:
        loop.move_to(r0 + motion, settle, ramp_steps)
        contours.append(loop.read("contour"))
    return np.column_stack(contours), initial


def explained_variance_small(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    shapes = CABLE_SHAPES[:2] if quick else CABLE_SHAPES
    num_motions = 4 if quick else 10
    amplitude = paper_scenario("cable").motion_amplitudes()  # +-5 % of the length, +-5 deg
    rng = np.random.default_rng(2020)
    table, windows = {k: [] for k in (1, 2, 3)}, []
    for heading, curvature in tqdm(shapes, desc="explained_variance_small", disable=not progress):
        motions = rng.uniform(-1.0, 1.0, size=(num_motions, 3)) * amplitude
        window, initial = cable_contours_around(heading, curvature, motions)
        eigenvalues = pca_subspace(window).eigenvalues
        for k in table:
            table[k].append(explained_variance(eigenvalues, k))
        windows.append((initial, window))
    _plot_shapes(windows, output / "explained_variance_small.png")
    header = "| k | " + " | ".join(f"trial {j + 1}" for j in range(len(shapes))) + " |"
    rule = "|---" * (len(shapes) + 1) + "|"
    rows = [f"| {k} | " + " | ".join(f"{v:.3f}" for v in table[k]) + " |" for k in table]
    paper = [f"| {k} (paper) | " + " | ".join(f"{v:.3f}" for v in PAPER_SMALL_MOTION[k]
                                             [:len(shapes)]) + " |" for k in table]
    lowest = {k: min(table[k]) for k in table}
    markdown = "\n".join([
        "## Explained variance, small motions (paper Table 1, Fig. test_k)", "",
        f"{len(shapes)} initial cable shapes (gantry, projected sensor), {num_motions} random "
        "tip motions each (+-5 % of the length, +-5 deg), PCA of the contours.", "",
        header, rule, *rows, *paper, "",
        f"Lowest measured: Upsilon(1) = {lowest[1]:.3f}, Upsilon(2) = {lowest[2]:.3f}, "
        f"Upsilon(3) = {lowest[3]:.3f}. The paper: k = 3 gives 0.999 in every trial.", "",
        "![shapes](explained_variance_small.png)", ""])
    return ExperimentOutput(markdown, {"upsilon": {str(k): v for k, v in table.items()},
                                       "shapes": [list(s) for s in shapes],
                                       "motions_per_shape": num_motions})


PAPER_LARGE_MOTION = (0.0, 0.5444, 0.7218, 0.8927, 0.9919, 0.9990)  # Upsilon(0..5)


def large_motions(rng: np.random.Generator, count: int, start: np.ndarray, clamp: np.ndarray,
                  length: float) -> np.ndarray:
    """``count`` gripper motions (m x 3, from ``start``): rotation uniform in
    [-pi/2, pi/2], translation uniform in +-106 % of the length per axis (the paper's
    range), drawn again while the tip would be further than 0.9 x length from the
    clamped tip (a cable cannot be stretched; the simulator would ring)."""
    motions = []
    while len(motions) < count:
        motion = np.array([*rng.uniform(-1.06, 1.06, 2) * length,
                           rng.uniform(-0.5 * np.pi, 0.5 * np.pi)])
        if np.linalg.norm(start[:2] + motion[:2] - clamp) < 0.9 * length:
            motions.append(motion)
    return np.array(motions)


def explained_variance_large(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """Paper Table "Explained variance ... large motion" and Fig. large_movement: PCA of
    M = 10 cable shapes after large motions, Upsilon(k) for k = 0..5; three draws."""
    scenario = paper_scenario("cable", robot="gantry")
    length, (heading, curvature) = scenario.object_length, CABLE_SHAPES[0]
    start, clamp = scenario.initial_pose_array(), np.array(scenario.object.left_tip[:2])
    draws = (1,) if quick else (1, 2, 3)
    num_motions = 4 if quick else 10
    table, windows, largest = [], [], []
    for draw in tqdm(draws, desc="explained_variance_large", disable=not progress):
        motions = large_motions(np.random.default_rng(draw), num_motions, start, clamp, length)
        window, initial = cable_contours_around(heading, curvature, motions, settle=1.0,
                                                ramp_steps=20)
        eigenvalues = pca_subspace(window).eigenvalues
        table.append([explained_variance(eigenvalues, k) for k in range(6)])
        windows.append((initial, window))
        largest.append(float(np.max(np.linalg.norm(motions[:, :2], axis=1)) / length))
    _plot_shapes(windows[:1], output / "explained_variance_large.png")
    rows = [f"| draw {d} (largest translation {100 * t:.0f} % of L) | "
            + " | ".join(f"{v:.4f}" for v in row) + " |"
            for d, row, t in zip(draws, table, largest, strict=True)]
    markdown = "\n".join([
        "## Explained variance, large motions (paper Table Explained_var_large)", "",
        f"Gantry, projected sensor, the default cable shape; {num_motions} motions each "
        "(rotation in [-pi/2, pi/2], translation up to 106 % of the length per axis, tip "
        "kept within 0.9 L of the clamp; ramped over 0.5 s, settled 1 s), PCA of the shapes.",
        "", "| | k = 0 | 1 | 2 | 3 | 4 | 5 |", "|---|---|---|---|---|---|---|", *rows,
        "| paper | " + " | ".join(f"{v:.4f}" for v in PAPER_LARGE_MOTION) + " |", "",
        "![shapes](explained_variance_large.png)", ""])
    return ExperimentOutput(markdown, {"upsilon": table, "largest_translation": largest})


def _plot_shapes(windows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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


PAPER_CORRELATION = ((-0.2819, -0.3343, 0.9887), (0.2607, -0.8547, -0.0465),
                     (0.9230, 0.3629, -0.1426))  # Table "Correlation", rows s1..s3


def feature_pose_correlation(grasp_point, seed: int = 7, num_motions: int = 10) -> np.ndarray:
    """rho[i, j]: correlation of PCA feature s_i with pose parameter j (x, y, theta) over
    random motions of the box (rotation in [-0.11, 0.09] rad, translation up to 15 % of
    its width), the box held at ``grasp_point`` (object frame)."""
    scenario = paper_scenario("box")
    scenario.object.grasp_point = list(grasp_point)
    width = scenario.object.width
    rng = np.random.default_rng(seed)
    motions = np.column_stack([rng.uniform(-0.15, 0.15, (num_motions, 2)) * width,
                               rng.uniform(-0.11, 0.09, num_motions)])
    loop = OpenLoop(make_station(scenario))
    r0 = scenario.initial_pose_array()
    contours, poses = [], []
    for motion in motions:
        loop.move_to(r0 + motion, 0.2)
        contours.append(loop.read("contour"))
        poses.append(loop.read("gripper_pose"))
    window, poses = np.column_stack(contours), np.array(poses)
    features = project(pca_subspace(window), window, 3).T  # (M, 3)
    return np.array([[np.corrcoef(features[:, i], poses[:, j])[0, 1] for j in range(3)]
                     for i in range(3)])


def rigid_feature_correlation(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """Paper Table "Correlation", for the box held near its end (our scenario) and held at
    its centre."""
    names = ("x", "y", "theta")
    cases = {"held 12 cm from its centre": [-0.12, 0.0], "held at its centre": [0.0, 0.0]}
    lines, numbers = ["## Rigid feature analysis (paper Table \"Correlation\")", "",
                      "Box, 10 random motions (translation up to 15 % of the width, rotation "
                      "in [-0.11, 0.09] rad); correlation of each PCA feature with the box "
                      "pose (x, y, theta of the held point). Signs are arbitrary.", ""], {}
    for label, grasp in tqdm(cases.items(), desc="rigid_feature_correlation",
                             disable=not progress):
        rho = feature_pose_correlation(grasp)
        numbers[label] = rho.tolist()
        lines += [f"{label}:", "", "| | x | y | theta | x (paper) | y (paper) | theta (paper) |",
                  "|---" * 7 + "|"]
        lines += [f"| s{i + 1} | " + " | ".join(f"{rho[i, j]:+.3f}" for j in range(3)) + " | "
                  + " | ".join(f"{v:+.3f}" for v in PAPER_CORRELATION[i]) + " |"
                  for i in range(3)]
        tied = [f"s{i + 1}-{names[int(np.argmax(np.abs(rho[i])))]}" for i in range(3)
                if np.max(np.abs(rho[i])) > 0.9]
        lines += ["", f"Tied to one parameter (|rho| > 0.9): {', '.join(tied) or 'none'}.", ""]
    lines += ["The paper finds each feature tied to one parameter. We see it when the box is "
              "held at its centre; held near its end, a rotation also sweeps the box sideways "
              "and the y and theta features mix.", ""]
    return ExperimentOutput("\n".join(lines), numbers)


def servo_log(scenario, target_offset, iterations: int, seed: int = 0):
    """Contours c_i and commanded poses r_i at every servo sample of a closed-loop run of
    exactly ``iterations`` iterations (held after termination, never stopped early)."""
    scenario.max_iterations = scenario.post_termination_iterations = iterations
    scenario.servo.stall_iterations = 0
    result = run(scenario, seed, target_offset, log_contours=True)
    # contour[j] was logged at t_j; pose_command[i] is the command decided at iteration i,
    # i.e. r_{i+1}, and contour[i + 1] = c_{i+1} was sampled with the robot there.
    contours = np.asarray(result["contour"])[1:]
    poses = np.vstack([scenario.initial_pose_array(), result["pose_command"][:-1]])
    return contours.T, poses.T


def one_step_predictions(contours, poses, window_size, tikhonov, scale, gains):
    """One-step prediction of s_{i+1} = s_i + L_i dr_i, receding horizon vs Broyden, with
    the ground truth s_{i+1} projected in the same basis U_i; returns (truth, {name: pred})."""
    M, k = window_size, 3
    truth, predictions = [], {"receding horizon": []} | {f"Broyden beta={b}": [] for b in gains}
    broyden = {}
    for i in range(M, contours.shape[1] - 1):
        window = contours[:, i - M:i + 1]
        subspace = pca_subspace(window)
        S = project(subspace, window, k)
        dS, dR = np.diff(S, axis=1), np.diff(poses[:, i - M:i + 1], axis=1) / scale[:, None]
        dr = (poses[:, i + 1] - poses[:, i]) / scale
        s_next = project(subspace, contours[:, i + 1], k)
        truth.append(s_next)
        L = estimate_interaction_matrix(dS, dR, tikhonov)
        predictions["receding horizon"].append(S[:, -1] + L @ dr)
        for b in gains:
            J = broyden.get(b, L)  # initialised once from the first full window
            if b in broyden:
                J = broyden_update(J, dR[:, -1], dS[:, -1], b)
            broyden[b] = J
            predictions[f"Broyden beta={b}"].append(S[:, -1] + J @ dr)
    return np.array(truth), {name: np.array(p) for name, p in predictions.items()}


def receding_horizon_vs_broyden(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """Paper Fig. RH_Brod: one-step prediction of (s1, s2, s3) along a cable servo run."""
    scenario = paper_scenario("cable", robot="gantry")
    config = scenario.servo
    iterations = 40 if quick else 300
    with tqdm(total=1, desc="receding_horizon_vs_broyden", disable=not progress) as bar:
        contours, poses = servo_log(scenario, np.array([-0.08, 0.04, 0.5]), iterations)
        bar.update(1)
    scale = scenario.motion_amplitudes()
    gains = (0.1, 0.5, 1.0)
    truth, predictions = one_step_predictions(contours, poses, config.window_size,
                                              config.tikhonov, scale, gains)
    rms = {name: np.sqrt(np.mean((p - truth) ** 2, axis=0)).tolist()
           for name, p in predictions.items()}
    _plot_predictions(truth, predictions, output / "receding_horizon_vs_broyden.png")
    rows = [f"| {name} | " + " | ".join(f"{v:.3f}" for v in values) + " |"
            for name, values in rms.items()]
    best = min(rms, key=lambda name: sum(rms[name]))
    markdown = "\n".join([
        "## Receding horizon vs Broyden (paper Fig. RH_Brod)", "",
        f"Cable (gantry, projected sensor), pca-inverse servo run of {iterations} iterations "
        "towards (-8 cm, 4 cm, 0.5 rad). At every iteration, the direct interaction matrix "
        "from the receding window (eq. intMatEst) or updated by Broyden predicts s_{i+1}; the "
        "truth is c_{i+1} projected in the same basis U_i. RMS prediction error (pixels):", "",
        "| estimate | s1 | s2 | s3 |", "|---|---|---|---|", *rows, "",
        f"Lowest total error: {best}. The paper: the receding horizon outperforms all three "
        "Broyden gains.", "", "![predictions](receding_horizon_vs_broyden.png)", ""])
    return ExperimentOutput(markdown, {"rms_prediction_error_px": rms,
                                       "iterations": iterations})


def _plot_predictions(truth, predictions, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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


def _compare_methods(title: str, runs: dict, path: Path, note: str) -> tuple[str, dict]:
    """Markdown table + ASE figure for runs {label: result.json dict}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    rows, numbers = [], {}
    for label, result in runs.items():
        ax.semilogy(result["ase"], label=label, lw=1)
        numbers[label] = {key: result[key] for key in ("status", "iterations", "final_ase",
                                                        "final_pose_error")}
        rows.append(f"| {label} | {result['status']} | {result['iterations']} | "
                    f"{_px(result['ase'][0], 2)} | {_px(result['final_ase'])} |")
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


def cable_methods(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """Paper Fig. sim_singlearm_DLO_ASE: the cable, one reachable target, both control laws
    and the Fourier baseline; and with contour noise."""
    jobs = {}
    cases = [("pca-inverse", 0.0, 0.01, 0.0), ("pca-direct", 0.0, 0.01, 0.0),
             ("fourier", 0.0, 0.01, 0.0), ("pca-inverse, noise 0.01 L", 2.77, 0.01, 0.0),
             ("pca-inverse, noise 0.01 L, alpha 0.1", 2.77, 0.1, 0.0),
             ("pca-inverse, noise 0.01 L, excitation 0.2", 2.77, 0.01, 0.2),
             ("fourier, noise 0.01 L", 2.77, 0.01, 0.0)]
    for label, noise, gain, excitation in cases:
        scenario = paper_scenario("cable", robot="gantry", method=label.split(",")[0])
        scenario.contour_noise_px, scenario.servo.gain = noise, gain
        scenario.servo.excitation = excitation
        scenario.max_iterations = 60 if quick else 1500
        jobs[label] = scenario_job(scenario, 0, (-0.08, 0.04, 0.5))
    runs = _run_all(jobs, progress, "cable_methods")
    markdown, numbers = _compare_methods(
        "Cable, reachable target (paper Figs. sim_singlearm_DLO, cable_sim3)", runs,
        output / "cable_methods.png",
        "Gantry, projected sensor, target (-8 cm, 4 cm, 0.5 rad). Noise: white Gaussian, "
        "sigma = 0.01 x the cable length in the image (0.5 m ~ 277 px -> 2.77 px), as the "
        "paper's Fig. cable_sim3. Fourier baseline: first-order coefficients (6 features), "
        "receding-horizon Jacobian, normalised control x a step of alpha x the cable length "
        "per iteration (`--method fourier`). Excitation: a seeded random motion of up to "
        "0.2 x the initial amplitudes added to every servo motion (not in the paper).")
    return ExperimentOutput(markdown, numbers)


def box_methods(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """Paper Fig. sim_singlearm_rigid_ASE: the box, two targets, both control laws and the
    image-moments baseline."""
    jobs = {}
    targets = {"target A": (0.05, 0.03, 0.2), "target B": (-0.06, 0.04, -0.3)}
    for target in targets:
        for method in ("pca-inverse", "pca-direct", "moments"):
            scenario = paper_scenario("box", method=method)
            scenario.max_iterations = 60 if quick else 3000
            jobs[f"{target}, {method}"] = scenario_job(scenario, 0, targets[target])
    runs = _run_all(jobs, progress, "box_methods")
    markdown, numbers = _compare_methods(
        "Rigid box, two targets (paper Fig. sim_singlearm_rigid_ASE)", runs,
        output / "box_methods.png",
        f"Gantry, projected sensor, targets {targets}. Image-moments baseline: centroid and "
        "orientation, analytic interaction matrix from the calibrated camera, normalised "
        "control x a step of alpha x the box length per iteration (`--method moments`).")
    return ExperimentOutput(markdown, numbers)


def cable_unreachable(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """Paper Fig. cable_sim2: an unreachable target. The target is the contour of the
    same cable clamped 8 cm further along x: no motion of the held tip can give it."""
    scenario = paper_scenario("cable", robot="gantry")
    other = paper_scenario("cable", robot="gantry")
    other.object.left_tip[0] += 0.08
    other.workspace.lower, other.workspace.upper = [-1.0, -1.0, -7.0], [1.0, 1.0, 7.0]
    target = record_contour_at(other, other.initial_pose_array())
    if quick:
        scenario.max_iterations, scenario.servo.stall_iterations = 80, 40
    with tqdm(total=1, desc="cable_unreachable", disable=not progress) as bar:
        result = run(scenario, 0, (0.0, 0.0, 0.0), target_contour=target)
        bar.update(1)
    markdown, numbers = _compare_methods(
        "Cable, unreachable target (paper Fig. cable_sim2)", {"pca-inverse": result},
        output / "cable_unreachable.png",
        "Target: the contour of the same cable clamped 8 cm further along x (no tip "
        "motion reaches it). The run stops when the best ASE has not improved by "
        f"{100 * scenario.servo.stall_tolerance:g} % for {scenario.servo.stall_iterations} "
        "iterations.")
    lowest = float(np.min(result["ase"]))
    markdown += (f"\nIt gets stuck at ASE {result['ase'][-1]:.2f} px (lowest {lowest:.2f}, "
                 f"from {result['ase'][0]:.2f}), reported as {result['status']}. The paper: "
                 "stuck in a local minimum.\n")
    numbers["lowest_ase"] = lowest
    return ExperimentOutput(markdown, numbers)


SWEEP_CELLS = [  # (object, scenario, sensor, gain override, methods); all on the LWR arm
    ("box", "box", "projected", None, ("pca-inverse", "pca-direct", "moments")),
    ("L-plate", "l_shape", "projected", None, ("pca-inverse", "pca-direct", "moments")),
    ("cable", "cable", "projected", None, ("pca-inverse", "pca-direct", "fourier")),
    ("box (handle)", "box_arm", "rendered", None, ("pca-inverse", "pca-direct", "moments")),
    ("cable", "cable", "rendered", 0.1, ("pca-inverse", "pca-direct", "fourier")),
]


def target_sweeps(output: Path, quick: bool, progress: bool,
                  targets: int = 50) -> ExperimentOutput:
    """Beyond the paper: per object, method and sensor, seeded random reachable targets
    (+-8 cm, +-0.35 rad; the cable +-7 cm, +-0.5 rad), LWR arm. Success = the paper's
    termination with final ASE < 1 px."""
    from benchmarks.target_sweep import run_sweep, summarize, sweep_offsets

    cells = SWEEP_CELLS[:1] if quick else SWEEP_CELLS
    count = 1 if quick else targets
    rows_md, numbers = [], {}
    for label, name, sensor, gain, methods in tqdm(cells, desc="target_sweeps",
                                                   disable=not progress):
        bounds = (0.07, 0.5) if name == "cable" else (0.08, 0.35)
        offsets = sweep_offsets(count, 2026, *bounds)
        for method in methods[:1] if quick else methods:
            rows = run_sweep([(name, "lwr", sensor, gain, method, j, offset,
                               {"servo": PAPER_LOOP}) for j, offset in enumerate(offsets)])
            summary = summarize(rows)
            numbers[f"{label}/{sensor}/{method}"] = {**summary, "rows": rows}
            rows_md.append(
                f"| {label} | {sensor} | {method} | {summary['successes']}/{summary['runs']} | "
                f"{summary['median_iterations']:.0f} | {summary['p90_iterations']:.0f} | "
                f"{summary['median_wall_s']:.1f} |")
    markdown = "\n".join([
        "## Random reachable targets (beyond the paper)", "",
        f"{count} seeded targets per cell, LWR arm; alpha as in each scenario (rendered cable "
        "0.1). Iterations include the M = 5 initialisation iterations.", "",
        "| object | sensor | method | success | median its | p90 its | median wall s |",
        "|---|---|---|---|---|---|---|", *rows_md, ""])
    return ExperimentOutput(markdown, numbers)


SPONGE_SENSORS = (("projected", None), ("rendered", 0.1))  # (sensor, gain override)
#: (label, scenario, robot, sensor, gain override) of the sponge sweeps.
SPONGE_CELLS = (("gantry, projected", "sponge", "gantry", "projected", None),
                ("gantry, rendered", "sponge", "gantry", "rendered", 0.1),
                ("LWR by a handle, rendered", "sponge_arm", "lwr", "rendered", None))


def sponge_targets(output: Path, quick: bool, progress: bool,
                   targets: int = 10) -> ExperimentOutput:
    """The sponge (paper Sect. 6, shape servoing of a deformable closed contour): seeded
    random targets (+-2 cm, +-0.2 rad) per sensor, gantry; success = the paper's
    termination with final ASE < 1 px; the cost of an iteration against the rigid box."""
    from benchmarks.target_sweep import run_sweep, summarize, sweep_offsets

    count = 1 if quick else targets
    offsets = sweep_offsets(count, 2026, 0.02, 0.2)
    rows_md, numbers = [], {}
    box = paper_scenario("box")
    box.max_iterations = 60
    box_run = run(box, 0, (0.05, 0.03, 0.2))
    box_ms = 1e3 * box_run["servo_wall_time_s"] / len(box_run["ase"])
    for label, name, robot, sensor, gain in tqdm(SPONGE_CELLS[:1] if quick else SPONGE_CELLS,
                                                 desc="sponge_targets", disable=not progress):
        options = {"servo": PAPER_LOOP, **({"max_iterations": 40} if quick else {})}
        rows = run_sweep([(name, robot, sensor, gain, "pca-inverse", j, offset, options)
                          for j, offset in enumerate(offsets)])
        summary = summarize(rows)
        iteration_ms = float(np.median([1e3 * row["servo_wall_time_s"] / max(row["frames"], 1)
                                        for row in rows]))
        numbers[label] = {**summary, "rows": rows, "iteration_ms": iteration_ms}
        shape = [np.hypot(*row["final_pose_error"][:2]) * 1e3 for row in rows
                 if row["converged"]]
        stalled = sum(row["status"] == "stalled" and row["final_ase"] < 1.0 for row in rows)
        rows_md.append(
            f"| {label} | {summary['successes']}/{summary['runs']} ({stalled} stalled below "
            f"1 px) | "
            f"{summary['median_iterations']:.0f} | {summary['p90_iterations']:.0f} | "
            f"{np.median([row['final_ase'] for row in rows]):.2f} | "
            f"{np.median(shape) if shape else float('nan'):.1f} | {iteration_ms:.0f} |")
    numbers["box_iteration_ms"] = box_ms
    markdown = "\n".join([
        "## The sponge: shape servoing (paper Sect. 6)", "",
        f"{count} seeded targets per cell (+-2 cm, +-0.2 rad), the far end clamped; alpha "
        "0.01 projected, 0.1 rendered; the LWR holds the sponge by a handle (`sponge_arm`). "
        "Success: the paper's termination with final ASE < 1 px. Final shape error: the "
        "gripper's distance from the target pose (the clamp fixes the rest). One servo "
        f"iteration of the rigid box (gantry, projected) costs {box_ms:.1f} ms here.",
        "", "| robot, sensor | success | median its | p90 its | median final ASE px | "
        "median pose error mm | ms / iteration |", "|---|---|---|---|---|---|---|",
        *rows_md, ""])
    return ExperimentOutput(markdown, numbers)


def contact_deformation(scenario, final_pose, contour) -> float:
    """Max distance (px) between ``contour`` and the contour the sponge would have at
    ``final_pose`` in free space (the contact arm removed): > 2 px means the contact
    shaped it."""
    free = copy.deepcopy(scenario)
    free.contact_arm = None
    loop = OpenLoop(make_station(free))
    loop.move_to(final_pose, scenario.settle_time)
    return float(np.max(np.linalg.norm((loop.read("contour") - contour).reshape(-1, 2),
                                       axis=1)))


def move_and_shape(output: Path, quick: bool, progress: bool) -> ExperimentOutput:
    """The paper's "move and shape" (its two rows): the sponge, free but for the gripper,
    moved into contact with a second, fixed arm and shaped against it; both sensors."""
    runs, lines = {}, []
    cases = [(f"move_and_shape_{n}", sensor, gain) for n in (1, 2)
             for sensor, gain in SPONGE_SENSORS]
    for name, sensor, gain in tqdm(cases[:1] if quick else cases, desc="move_and_shape",
                                   disable=not progress):
        scenario = paper_scenario(name, sensor=sensor)
        if gain is not None:
            scenario.servo.gain = gain
        if quick:
            scenario.max_iterations = 20
        result = run(scenario, 0, log_contours=True)
        end = result["iterations"]
        contact = contact_deformation(scenario, np.asarray(result["pose"][end]),
                                      np.asarray(result["contour"][end]))
        runs[f"{name}, {sensor}"] = result
        lines.append(f"| {name} | {sensor} | {result['status']} | {result['iterations']} | "
                     f"{_px(result['ase'][0], 2)} | {_px(result['final_ase'])} | {contact:.1f} "
                     f"({'contact' if contact > 2.0 else 'no contact'}) |")
        result["contact_deformation_px"] = contact
        result.pop("contour")
    figure = output / "move_and_shape.png"
    _plot_terminated(runs, figure)
    markdown = "\n".join([
        "## Move and shape (paper Sect. 6, two rows)", "",
        "The sponge held at one end by the gantry, otherwise free; a second KUKA LWR IV fixed "
        "in the workspace (joints locked), its tool a post on the table. The target contour is "
        "recorded after pressing the sponge into the post; the servo starts in free space. "
        "Contact: the final contour's largest distance from the contour of the sponge at the "
        "same gripper pose without the post.", "",
        "| scenario | sensor | status | iterations | ASE_0 | final ASE | contact deformation "
        "px |", "|---|---|---|---|---|---|---|", *lines, "", f"![ASE]({figure.name})", ""])
    numbers = {label: {key: result[key] for key in (
        "status", "iterations", "final_ase", "final_pose_error", "contact_deformation_px",
        "ase")} for label, result in runs.items()}
    return ExperimentOutput(markdown, numbers)


def _plot_terminated(runs: dict, path: Path) -> None:
    """ASE per run as the paper's figures: blue before termination, red after."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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


EXPERIMENTS = {"explained_variance_small": explained_variance_small,
               "explained_variance_large": explained_variance_large,
               "rigid_feature_correlation": rigid_feature_correlation,
               "receding_horizon_vs_broyden": receding_horizon_vs_broyden,
               "cable_methods": cable_methods,
               "box_methods": box_methods,
               "cable_unreachable": cable_unreachable,
               "target_sweeps": target_sweeps,
               "sponge_targets": sponge_targets,
               "move_and_shape": move_and_shape}


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.reproduce",
                                 description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"experiments to run (default: all): {sorted(EXPERIMENTS)}")
    parser.add_argument("--output", type=Path, required=True, help="report directory")
    parser.add_argument("--quick", action="store_true", help="reduced version (tests)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--sweep-targets", type=int, default=50,
                        help="targets per cell of target_sweeps (default 50)")
    add_cluster_arguments(parser)  # the sweeps' and method comparisons' cases
    args = parser.parse_args(argv)
    if args.sweep_targets < 1:
        parser.error("--sweep-targets must be >= 1")
    unknown = sorted(set(args.names) - set(EXPERIMENTS))
    if unknown:
        parser.error(f"unknown experiment(s) {unknown}; choose from {sorted(EXPERIMENTS)}")
    args.output.mkdir(parents=True, exist_ok=True)
    sections, numbers = ["# Reproduction report", ""], {}
    with contextlib.ExitStack() as stack:
        try:  # one client for everything
            stack.enter_context(sweep_cluster(args.workers, args.scheduler))
        except ValueError as error:
            parser.error(str(error))
        for name in args.names or list(EXPERIMENTS):
            options = {"targets": args.sweep_targets} if name == "target_sweeps" else {}
            result = EXPERIMENTS[name](args.output, args.quick, not args.quiet, **options)
            sections.append(result.markdown)
            numbers[name] = result.numbers
    (args.output / "report.md").write_text("\n".join(sections))
    (args.output / "results.json").write_text(json.dumps(numbers, indent=1))
    print(f"report: {args.output / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
