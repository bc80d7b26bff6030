"""The paper's analyses of the feature and the estimator (Sect. 5): explained variance
for small and large motions, the rigid feature's correlation with the pose, and the
receding horizon against Broyden's update."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.experiments.common import (
    CLAIM_MARGIN,
    CLAIM_SEEDS,
    GANTRY_WORKSPACE,
    READINGS,
    Experiment,
    claim_text,
    paired_verdict,
    paper_scenario,
    plot_predictions,
    plot_shapes,
    table,
)
from diagrams.run import run
from diagrams.station import OpenLoop, make_station
from systems.interaction_matrix_estimator import broyden_update, estimate_interaction_matrix
from systems.pca_feature import explained_variance, pca_subspace, project

#: Six distinct initial cable shapes: (left tip heading, initial curvature 1/m).
CABLE_SHAPES = ((1.22, 4.0), (1.4, 4.5), (1.6, 3.5), (1.1, 5.0), (2.0, 4.0), (1.8, 5.0))
PAPER_SMALL_MOTION = {  # Table "Explained variance for the 6 trials with small motion"
    1: (0.727, 0.795, 0.871, 0.847, 0.847, 0.705),
    2: (0.992, 0.995, 0.996, 0.997, 0.997, 0.994),
    3: (0.999, 0.999, 0.999, 0.999, 0.999, 0.999),
}


def cable_contours_around(heading: float, curvature: float, motions: np.ndarray,
                          settle: float = 0.3, ramp_steps: int = 1
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Contours (2K x m) of the cable after each motion (m x 3, relative to the initial
    gripper pose), held by the gantry, seen by the projected sensor; and the initial one.
    With ``ramp_steps`` > 1 the gripper goes to each pose through that many equally
    spaced commands, ``settle`` / 2 apart in total, then settles for ``settle``, so that
    large motions stay quasi-static."""
    tip = paper_scenario("cable", robot="gantry").object.left_tip
    # The gantry reaches further than the arm's default workspace box.
    scenario = paper_scenario("cable", f"object.left_tip={[*tip[:2], heading]}",
                              f"object.initial_curvature={curvature!r}", *GANTRY_WORKSPACE,
                              robot="gantry")
    loop = OpenLoop(make_station(scenario))
    r0 = scenario.initial_pose_array()
    initial = loop.read("contour")
    contours = []
    for motion in motions:
        loop.move_to(r0 + motion, settle, ramp_steps)
        contours.append(loop.read("contour"))
    return np.column_stack(contours), initial


def explained_variance_small(output: Path, quick: bool, progress: bool) -> dict:
    """Paper Table "Explained variance ... small motion" and Fig. test_k: six distinct
    initial cable shapes; around each, M = 10 random motions of the held tip (+-5 % of the
    length, +-5 deg); PCA of the contours; Upsilon(k) for k = 1, 2, 3."""
    shapes = CABLE_SHAPES[:2] if quick else CABLE_SHAPES
    num_motions = 4 if quick else 10
    amplitude = paper_scenario("cable").motion_amplitudes()  # +-5 % of the length, +-5 deg
    rng = np.random.default_rng(2020)
    upsilon, windows = {k: [] for k in (1, 2, 3)}, []
    for heading, curvature in tqdm(shapes, desc="explained_variance_small", disable=not progress):
        motions = rng.uniform(-1.0, 1.0, size=(num_motions, 3)) * amplitude
        window, initial = cable_contours_around(heading, curvature, motions)
        eigenvalues = pca_subspace(window).eigenvalues
        for k in upsilon:
            upsilon[k].append(explained_variance(eigenvalues, k))
        windows.append((initial, window))
    plot_shapes(windows, output / "explained_variance_small.png")
    return {"upsilon": {str(k): v for k, v in upsilon.items()},
            "shapes": [list(shape) for shape in shapes], "motions_per_shape": num_motions}


def render_explained_variance_small(numbers: dict) -> list[tuple[str, str]]:
    upsilon, trials = numbers["upsilon"], len(numbers["shapes"])
    rows = [[k, *(f"{v:.3f}" for v in values)] for k, values in upsilon.items()]
    rows += [[f"{k} (paper)", *(f"{v:.3f}" for v in PAPER_SMALL_MOTION[int(k)][:trials])]
             for k in upsilon]
    lowest = {k: min(values) for k, values in upsilon.items()}
    return [
        ("title", "## Explained variance, small motions (paper Table 1, Fig. test_k)"),
        ("setup", f"{trials} initial cable shapes (gantry, projected sensor), "
                  f"{numbers['motions_per_shape']} random tip motions each (+-5 % of the "
                  "length, +-5 deg), PCA of the contours."),
        ("table", table(["k", *(f"trial {j + 1}" for j in range(trials))], rows)),
        ("verdict", f"Lowest measured: Upsilon(1) = {lowest['1']:.3f}, Upsilon(2) = "
                    f"{lowest['2']:.3f}, Upsilon(3) = {lowest['3']:.3f}. The paper: k = 3 "
                    "gives 0.999 in every trial."),
        ("figure", "![shapes](explained_variance_small.png)")]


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


def explained_variance_large(output: Path, quick: bool, progress: bool) -> dict:
    """Paper Table "Explained variance ... large motion" and Fig. large_movement: PCA of
    M = 10 cable shapes after large motions, Upsilon(k) for k = 0..5; three draws."""
    scenario = paper_scenario("cable", robot="gantry")
    length, (heading, curvature) = scenario.object_length, CABLE_SHAPES[0]
    start, clamp = scenario.initial_pose_array(), np.array(scenario.object.left_tip[:2])
    draws = (1,) if quick else (1, 2, 3)
    num_motions = 4 if quick else 10
    upsilon, windows, largest = [], [], []
    for draw in tqdm(draws, desc="explained_variance_large", disable=not progress):
        motions = large_motions(np.random.default_rng(draw), num_motions, start, clamp, length)
        window, initial = cable_contours_around(heading, curvature, motions, settle=1.0,
                                                ramp_steps=20)
        eigenvalues = pca_subspace(window).eigenvalues
        upsilon.append([explained_variance(eigenvalues, k) for k in range(6)])
        windows.append((initial, window))
        largest.append(float(np.max(np.linalg.norm(motions[:, :2], axis=1)) / length))
    plot_shapes(windows[:1], output / "explained_variance_large.png")
    return {"upsilon": upsilon, "largest_translation": largest, "draws": list(draws),
            "motions": num_motions}


def render_explained_variance_large(numbers: dict) -> list[tuple[str, str]]:
    rows = [[f"draw {d} (largest translation {100 * t:.0f} % of L)",
             *(f"{v:.4f}" for v in row)] for d, row, t in zip(
                 numbers["draws"], numbers["upsilon"], numbers["largest_translation"],
                 strict=True)]
    rows.append(["paper", *(f"{v:.4f}" for v in PAPER_LARGE_MOTION)])
    return [
        ("title", "## Explained variance, large motions (paper Table Explained_var_large)"),
        ("setup", f"Gantry, projected sensor, the default cable shape; {numbers['motions']} "
                  "motions each (rotation in [-pi/2, pi/2], translation up to 106 % of the "
                  "length per axis, tip kept within 0.9 L of the clamp; ramped over 0.5 s, "
                  "settled 1 s), PCA of the shapes."),
        ("table", table(["", "k = 0", "1", "2", "3", "4", "5"], rows)),
        ("figure", "![shapes](explained_variance_large.png)")]


PAPER_CORRELATION = ((-0.2819, -0.3343, 0.9887), (0.2607, -0.8547, -0.0465),
                     (0.9230, 0.3629, -0.1426))  # Table "Correlation", rows s1..s3


def feature_pose_correlation(grasp_point, seed: int = 7, num_motions: int = 10) -> np.ndarray:
    """rho[i, j]: correlation of PCA feature s_i with pose parameter j (x, y, theta) over
    random motions of the box (rotation in [-0.11, 0.09] rad, translation up to 15 % of
    its width), the box held at ``grasp_point`` (object frame)."""
    scenario = paper_scenario("box", f"object.grasp_point={list(grasp_point)}")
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


CORRELATION_GRASPS = {"held 12 cm from its centre": [-0.12, 0.0],
                      "held at its centre": [0.0, 0.0]}


def rigid_feature_correlation(output: Path, quick: bool, progress: bool) -> dict:
    """Paper Table "Correlation", for the box held near its end (our scenario) and held at
    its centre."""
    del output, quick
    return {label: feature_pose_correlation(grasp).tolist() for label, grasp in tqdm(
        CORRELATION_GRASPS.items(), desc="rigid_feature_correlation", disable=not progress)}


def render_rigid_feature_correlation(numbers: dict) -> list[tuple[str, str]]:
    names = ("x", "y", "theta")
    parts = [("title", '## Rigid feature analysis (paper Table "Correlation")'),
             ("setup", "Box, 10 random motions (translation up to 15 % of the width, rotation "
                       "in [-0.11, 0.09] rad); correlation of each PCA feature with the box "
                       "pose (x, y, theta of the held point). Signs are arbitrary.")]
    for label in CORRELATION_GRASPS:
        rho = np.asarray(numbers[label])
        rows = [[f"s{i + 1}", *(f"{rho[i, j]:+.3f}" for j in range(3)),
                 *(f"{v:+.3f}" for v in PAPER_CORRELATION[i])] for i in range(3)]
        tied = [f"s{i + 1}-{names[int(np.argmax(np.abs(rho[i])))]}" for i in range(3)
                if np.max(np.abs(rho[i])) > 0.9]
        key = "end" if "12 cm" in label else "centre"
        parts += [(f"table_{key}", f"{label}:\n\n" + table(
            ["", "x", "y", "theta", "x (paper)", "y (paper)", "theta (paper)"], rows)),
            (f"tied_{key}", f"Tied to one parameter (|rho| > 0.9): {', '.join(tied) or 'none'}.")]
    parts.append(("verdict", "The paper finds each feature tied to one parameter. We see it "
                             "when the box is held at its centre; held near its end, a rotation "
                             "also sweeps the box sideways and the y and theta features mix."))
    return parts


def servo_log(scenario, target_offset, seed: int = 0):
    """Contours c_i and commanded poses r_i at every servo sample of a closed-loop run of
    ``scenario`` (set to run exactly its ``max_iterations``: held after termination, never
    stopped early: see ``receding_horizon_vs_broyden``)."""
    result = run(scenario, seed, target_offset, log_contours=True)
    # contour[j] was logged at t_j; pose_command[i] is the command decided at iteration i,
    # i.e. r_{i+1}, and contour[i + 1] = c_{i+1} was sampled with the robot there.
    contours = np.asarray(result["contour"])[1:]
    poses = np.vstack([scenario.initial_pose_array(), result["pose_command"][:-1]])
    return contours.T, poses.T


BROYDEN_GAINS = (0.1, 0.5, 1.0)
RECEDING = "receding horizon"


def one_step_predictions(contours, poses, window_size, tikhonov, scale, gains):
    """One-step prediction of s_{i+1} = s_i + L_i dr_i, receding horizon vs Broyden, with
    the ground truth s_{i+1} projected in the same basis U_i; returns (truth, {name: pred})."""
    M, k = window_size, 3
    truth, predictions = [], {RECEDING: []} | {f"Broyden beta={b}": [] for b in gains}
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
        predictions[RECEDING].append(S[:, -1] + L @ dr)
        for b in gains:
            J = broyden.get(b, L)  # initialised once from the first full window
            if b in broyden:
                J = broyden_update(J, dR[:, -1], dS[:, -1], b)
            broyden[b] = J
            predictions[f"Broyden beta={b}"].append(S[:, -1] + J @ dr)
    return np.array(truth), {name: np.array(p) for name, p in predictions.items()}


def receding_horizon_vs_broyden(output: Path, quick: bool, progress: bool) -> dict:
    """Paper Fig. RH_Brod: one-step prediction of (s1, s2, s3) along a cable servo run,
    under each reading and over ``CLAIM_SEEDS`` (two in the quick version); the servo keeps
    moving after termination (no hold), so that the window keeps learning for the whole
    run. The table and the figure are the first seed's run; the claims are judged on every
    seed's total RMS error, paired."""
    iterations = 40 if quick else 300
    seeds = CLAIM_SEEDS[:2] if quick else CLAIM_SEEDS
    numbers = {"iterations": iterations, "seeds": list(seeds), "readings": {}, "totals": {}}
    for control in tqdm(READINGS, desc="receding_horizon_vs_broyden", disable=not progress):
        # The termination must not steer this run: no hold, and no settling (a settle
        # commands the pose the robot was at, a step back the predictions would count).
        scenario = paper_scenario("cable", f"max_iterations={iterations}",
                                  f"post_termination_iterations={iterations}",
                                  "servo.stall_iterations=0", "servo.hold_on_convergence=false",
                                  "servo.settle_lag=100", control=control, robot="gantry")
        config, totals = scenario.servo, {}
        for seed in seeds:
            contours, poses = servo_log(scenario, np.array([-0.08, 0.04, 0.5]), seed)
            truth, predictions = one_step_predictions(
                contours, poses, config.window_size, config.tikhonov,
                scenario.motion_amplitudes(), BROYDEN_GAINS)
            rms = {name: np.sqrt(np.mean((p - truth) ** 2, axis=0)).tolist()
                   for name, p in predictions.items()}
            for name, values in rms.items():
                totals.setdefault(name, []).append(float(sum(values)))
            if seed == seeds[0]:
                numbers["readings"][control] = rms
                if control == READINGS[0]:
                    plot_predictions(truth, predictions,
                                     output / "receding_horizon_vs_broyden.png")
        numbers["totals"][control] = totals
    return numbers


def broyden_claims(totals: dict) -> list[tuple[str, str]]:
    """The paper's claims of Fig. RH_Brod on one reading's total RMS errors over the seeds
    (paired): the receding horizon lower than every Broyden gain; Broyden the worse the
    more it trusts the latest step (beta 0.1 < 0.5 < 1.0)."""
    broyden = [f"Broyden beta={b}" for b in BROYDEN_GAINS]
    return [("the receding horizon predicts better than every Broyden gain", claim_text(
                [paired_verdict(totals[RECEDING], totals[name]) for name in broyden],
                "lower")),
            ("Broyden predicts the worse the larger its gain", claim_text(
                [paired_verdict(totals[a], totals[b])
                 for a, b in zip(broyden, broyden[1:], strict=False)], "lower"))]


def render_receding_horizon_vs_broyden(numbers: dict) -> list[tuple[str, str]]:
    seeds = numbers["seeds"]
    parts = [("title", "## Receding horizon vs Broyden (paper Fig. RH_Brod)"),
             ("setup", f"Cable (gantry, projected sensor), pca-inverse servo run of "
                       f"{numbers['iterations']} iterations towards (-8 cm, 4 cm, 0.5 rad), "
                       "the paper profile, each reading of its control normalisation (the "
                       "servo keeps moving after termination). At every iteration, the "
                       "direct interaction matrix from the receding window (eq. intMatEst) or "
                       "updated by Broyden predicts s_{i+1}; the truth is c_{i+1} projected "
                       f"in the same basis U_i. RMS prediction error (pixels), seed {seeds[0]} "
                       f"(the figure's run), and the total (s1 + s2 + s3) over {len(seeds)} "
                       "seeds of the initial motions (median, and the range):")]
    for reading, rms in numbers["readings"].items():
        totals = numbers["totals"][reading]
        parts.append((f"table_{reading}", f"{reading} control:\n\n" + table(
            ["estimate", "s1", "s2", "s3", f"total over {len(seeds)} seeds"],
            [[name, *(f"{v:.3f}" for v in values),
              f"{np.median(totals[name]):.2f} ({min(totals[name]):.2f} - "
              f"{max(totals[name]):.2f})"] for name, values in rms.items()])))
    claims = {reading: broyden_claims(totals) for reading, totals in numbers["totals"].items()}
    names = [claim for claim, _ in next(iter(claims.values()))]
    parts += [("claims", table(["the paper's claim", *(f"{r} control" for r in claims)],
                               [[name, *(dict(rows)[name] for rows in claims.values())]
                                for name in names])),
              ("verdict", f"Judged on the total error over the {len(seeds)} seeds, paired by "
                          f"seed: lower when the mean relative difference exceeds "
                          f"{CLAIM_MARGIN:.0%}, a tie within it, *undecided* within two "
                          "standard errors of that bound. The paper: the receding horizon "
                          "outperforms all three Broyden gains."),
              ("figure", f"![predictions](receding_horizon_vs_broyden.png) ({READINGS[0]} "
                         f"control, seed {seeds[0]})")]
    return parts


EXPERIMENTS = (
    Experiment("explained_variance_small", explained_variance_small,
               render_explained_variance_small),
    Experiment("explained_variance_large", explained_variance_large,
               render_explained_variance_large),
    Experiment("rigid_feature_correlation", rigid_feature_correlation,
               render_rigid_feature_correlation),
    Experiment("receding_horizon_vs_broyden", receding_horizon_vs_broyden,
               render_receding_horizon_vs_broyden),
)
