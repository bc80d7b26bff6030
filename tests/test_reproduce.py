"""The reproduction report runs (reduced) and its numbers are what the paper's method
predicts, so it cannot silently rot."""

import json

import numpy as np
import pytest

from benchmarks.reproduce import main

#: Reduced, quiet, serial (no Dask cluster to start).
QUICK = ["--quick", "--quiet", "--workers", "0"]
FULL = ["--quiet", "--workers", "0"]


@pytest.mark.slow
def test_large_motions_stay_reachable_and_need_more_components(tmp_path):
    from benchmarks.experiments.features import large_motions

    start, clamp = np.array([0.0, 0.1, 0.0]), np.array([0.25, -0.25])
    motions = large_motions(np.random.default_rng(0), 20, start, clamp, 0.5)
    assert np.all(np.abs(motions[:, 2]) <= np.pi / 2)
    assert np.all(np.abs(motions[:, :2]) <= 0.53)
    assert np.all(np.linalg.norm(start[:2] + motions[:, :2] - clamp, axis=1) < 0.45)
    assert main(["explained_variance_large", "--output", str(tmp_path), *QUICK]) == 0
    (upsilon,) = json.loads((tmp_path / "results.json").read_text())[
        "explained_variance_large"]["upsilon"]
    assert upsilon[0] == 0 and np.all(np.diff(upsilon) >= 0)
    assert upsilon[1] < 0.95  # large motions are not one-dimensional


@pytest.mark.slow  # the default suite keeps its minute
def test_quick_explained_variance_report(tmp_path):
    assert main(["explained_variance_small", "--output", str(tmp_path), *QUICK]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())["explained_variance_small"]
    upsilon = numbers["upsilon"]
    assert len(upsilon["3"]) == 2 and numbers["motions_per_shape"] == 4
    # k = n = 3 explains the small-motion shapes almost entirely (paper: 0.999).
    assert min(upsilon["3"]) > 0.99
    assert all(a <= b <= c for a, b, c in zip(upsilon["1"], upsilon["2"], upsilon["3"],
                                              strict=True))
    report = (tmp_path / "report.md").read_text()
    assert "Explained variance, small motions" in report
    assert (tmp_path / "explained_variance_small.png").stat().st_size > 5_000


def test_unknown_experiment_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["nope", "--output", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "unknown experiment" in capsys.readouterr().err


def test_rigid_features_are_each_tied_to_one_pose_parameter_when_held_at_the_centre(tmp_path):
    assert main(["rigid_feature_correlation", "--output", str(tmp_path), *FULL]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())["rigid_feature_correlation"]
    centre = np.abs(np.array(numbers["held at its centre"]))
    assert np.all(centre.max(axis=1) > 0.9)
    assert sorted(np.argmax(centre, axis=1)) == [0, 1, 2]  # one parameter per feature


@pytest.mark.slow
def test_receding_horizon_against_broyden_is_judged_over_seeds(tmp_path):
    """The paper (Fig. RH_Brod): over a long run the receding horizon outperforms all
    three Broyden gains, since Broyden accumulates estimates made in old bases; the more
    Broyden trusts the latest step, the worse. Judged over twenty seeds of the paper profile's
    300-iteration cable runs, paired (one run decided nothing: 1 % apart on seed 0, flipped
    by another machine's round-off). A verdict is a claim's (reproduced, not, a tie) or
    undecided, and the one ordering theory is sure of holds, decided, under both readings:
    Broyden at beta = 1, which trusts the last step alone, predicts worse than the
    receding window."""
    from benchmarks.experiments.common import CLAIM_MARGIN, UNDECIDED, paired_verdict
    from benchmarks.experiments.features import RECEDING, broyden_claims

    assert main(["receding_horizon_vs_broyden", "--output", str(tmp_path), *FULL]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())["receding_horizon_vs_broyden"]
    assert set(numbers["readings"]) == set(numbers["totals"]) == {"normalized", "proportional"}
    for totals in numbers["totals"].values():
        assert set(totals) == {RECEDING, "Broyden beta=0.1", "Broyden beta=0.5",
                               "Broyden beta=1.0"}
        assert all(len(values) == len(numbers["seeds"]) == 20 for values in totals.values())
        assert {text for _, text in broyden_claims(totals)} <= {
            "reproduced", "not reproduced", f"tie (within {CLAIM_MARGIN:.0%})", UNDECIDED}
        judged = paired_verdict(totals[RECEDING], totals["Broyden beta=1.0"])
        assert judged["verdict"] == "lower" and judged["decided"]
    assert "| the receding horizon predicts better than every Broyden gain |" in \
        (tmp_path / "report.md").read_text()
    assert (tmp_path / "receding_horizon_vs_broyden.png").stat().st_size > 10_000


def test_a_claim_is_decided_over_paired_seeds_with_a_margin():
    """Lower, higher or a tie by the mean paired relative difference against the margin;
    undecided within two standard errors of it; nonsense refused in one line."""
    from benchmarks.experiments.common import (
        CLAIM_MARGIN,
        UNDECIDED,
        claim_text,
        paired_verdict,
    )

    base = np.array([10.0, 40.0, 20.0, 70.0, 15.0])
    lower = paired_verdict(base, base * 1.5)
    assert lower["verdict"] == "lower" and lower["decided"] and lower["seeds"] == 5
    assert paired_verdict(base * 1.5, base)["verdict"] == "higher"
    same = paired_verdict(base, base * (1 + np.array([0.01, -0.02, 0.0, 0.02, -0.01])))
    assert same["verdict"] == "tie" and same["decided"]
    noisy = paired_verdict(base, base * (1 + np.array([0.4, -0.3, 0.5, -0.2, 0.1])))
    assert not noisy["decided"]
    edge = paired_verdict(base, base * (1 + CLAIM_MARGIN + np.array([0.0, 0.01, -0.01, 0.0,
                                                                     0.0])))
    assert not edge["decided"]  # at the bound: another set of runs may say either
    assert claim_text([lower, lower], "lower") == "reproduced"
    assert claim_text([lower, same], "lower").startswith("tie")
    assert claim_text([lower, paired_verdict(base * 1.5, base)], "lower") == "not reproduced"
    assert claim_text([noisy], "lower") == claim_text([same, noisy], "lower") == UNDECIDED
    for a, b in (([1.0], [1.0, 2.0]), ([], []), ([np.nan], [1.0]), ([-1.0], [1.0])):
        with pytest.raises(ValueError, match="paired costs"):
            paired_verdict(a, b)


@pytest.mark.slow
def test_method_comparisons_show_which_reading_reproduces_the_paper(tmp_path):
    """Quick version (60 iterations), the paper profile: with every method normalised
    (the profile's reading) our laws converge within the cap on the box, as fast as the
    moments, and under the paper's noise on the cable; with our law proportional they are
    still far from the target at the cap (the full runs take ~400 iterations on the box
    and stall on the cable). A baseline runs the same under both readings."""
    assert main(["cable_methods", "box_methods", "--output", str(tmp_path), *QUICK]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())
    cable, box = (numbers[name]["readings"] for name in ("cable_methods", "box_methods"))
    assert set(cable) == set(box) == {"normalized", "proportional"}
    normalized, proportional = box["normalized"], box["proportional"]
    for target in ("target A", "target B"):
        for method in ("pca-inverse", "pca-direct"):
            label = f"{target}, {method}"
            assert normalized[label]["status"] == "converged"
            assert normalized[label]["iterations"] < 45
            assert proportional[label]["status"] != "converged"
            assert proportional[label]["final_ase"] > normalized[label]["final_ase"]
        assert normalized[f"{target}, moments"] == proportional[f"{target}, moments"]
    assert cable["normalized"]["pca-inverse, noise 0.01 L"]["status"] == "converged"
    assert cable["proportional"]["pca-inverse, noise 0.01 L"]["final_ase"] > 1.0
    assert cable["normalized"]["fourier"] == cable["proportional"]["fourier"]
    assert numbers["box_methods"]["seeds"] == [0, 1]  # the claims are judged over seeds
    assert "| both control laws similar (within 1.5x) |" in (tmp_path / "report.md").read_text()


@pytest.mark.slow
def test_target_sweeps_report_success_rate_and_percentiles(tmp_path):
    assert main(["target_sweeps", "--output", str(tmp_path), *QUICK]) == 0
    cells = json.loads((tmp_path / "results.json").read_text())["target_sweeps"]["cells"]
    assert set(cells) == {"box/projected/pca-inverse/normalized",
                          "box/projected/pca-inverse/proportional"}
    for cell in cells.values():
        assert cell["runs"] == 1 and len(cell["rows"]) == 1 and cell["successes"] == 1
        assert cell["median_iterations"] == cell["p90_iterations"]
    # The normalised step is the faster reading (measured: 30 vs 403 iterations).
    assert cells["box/projected/pca-inverse/normalized"]["median_iterations"] < \
        cells["box/projected/pca-inverse/proportional"]["median_iterations"] / 5
    assert "| box | projected | pca-inverse | normalized |" in (tmp_path / "report.md").read_text()


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_unreachable_target_is_not_converged_under_either_reading(tmp_path):
    assert main(["cable_unreachable", "--output", str(tmp_path), *QUICK]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())["cable_unreachable"]
    for run in numbers["readings"].values():
        assert run["status"] in ("stalled", "max_iterations")
        assert run["lowest_ase"] > 1.0


@pytest.mark.slow
def test_sponge_experiments_run_and_report(tmp_path):
    assert main(["sponge_targets", "move_and_shape", "--output", str(tmp_path), *QUICK]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())
    cell = numbers["sponge_targets"]["cells"]["gantry, projected/normalized"]
    (row,) = cell["rows"]
    assert row["frames"] == 40 or row["converged"]
    # A servo iteration of the FEM sponge costs more than the rigid box's.
    assert cell["iteration_ms"] > numbers["sponge_targets"]["box_iteration_ms"]
    (case,) = numbers["move_and_shape"]["runs"].values()
    assert case["final_ase"] < case["initial_ase"] and case["contact_deformation_px"] >= 0.0
    assert (tmp_path / "move_and_shape.png").stat().st_size > 5_000


@pytest.mark.slow
def test_our_default_loop_and_the_step_policies_report(tmp_path):
    """Quick versions: one target each; the adaptive policy converges on the box target
    (78 iterations: on to every sample within 2 px) where the constant alpha = 0.01 is
    still far from it at the 100-iteration cap (it needs 1138)."""
    assert main(["default_targets", "step_policies", "--output", str(tmp_path), *QUICK]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())
    (scene,) = numbers["default_targets"]["cells"].values()
    assert scene["successes"] == 1 and scene["median_iterations"] < 40
    cells = numbers["step_policies"]["cells"]
    assert cells["box, projected/adaptive"]["successes"] == 1
    assert cells["box, projected/constant"]["successes"] == 0
    report = (tmp_path / "report.md").read_text()
    assert "| box, projected | 0/1 (1 max_iterations), - / - its, - mm | 1/1," in report


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_results_merge_and_the_report_renders_from_them(tmp_path):
    """A second experiment keeps the first's numbers; the report renders from the file."""
    from benchmarks.reproduce import render_report

    assert main(["cable_unreachable", "--output", str(tmp_path), *QUICK]) == 0
    assert main(["explained_variance_small", "--output", str(tmp_path), *QUICK]) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    assert set(results) == {"cable_unreachable", "explained_variance_small"}
    report = (tmp_path / "report.md").read_text()
    assert report == render_report(results)
    assert report.index("Explained variance") < report.index("unreachable")


@pytest.mark.slow
def test_the_spatial_experiments_run_and_report_the_true_shape_error(tmp_path):
    """Quick versions of the deformables' experiments: spatial_targets has a cell per
    scene in space with its shape errors; on an in-plane target the three-DoF plate
    servo ends on the target's shape; the 3-D move-and-shape's target is really pressed
    (its contact mark measured: 23 mm)."""
    assert main(["spatial_targets", "dof_and_local_minima", "move_and_shape_3d", "--output",
                 str(tmp_path), *QUICK]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())
    scenes = numbers["spatial_targets"]["scenes"]
    assert set(scenes) == {"cable_3d", "sponge_6dof"}
    for scene in scenes.values():
        ((key, cell),) = scene["cells"].items()
        assert key == "projected/2d/constant" and len(cell["rows"]) == 1
        assert cell["rows"][0]["final_shape_error_mm"] is not None
    plane = numbers["dof_and_local_minima"]["cells"]["plate_6dof/2d/m = 3 (x, y, rz)"]
    assert plane["successes"] == 1 and plane["max_end_shape_error_mm"] < 0.1
    assert numbers["move_and_shape_3d"]["contact_deformation_mm"] > 5.0
    report = (tmp_path / "report.md").read_text()
    assert "| cable_3d | projected | 2d | constant (alpha 0.01) |" in report
    assert "## DoF and local minima" in report and "## Move and shape in space" in report


@pytest.mark.slow
def test_the_camera_errors_and_the_cable_dofs_run_and_report(tmp_path):
    """Quick versions: the rendered camera's contour on plate_6dof is off the exact
    projection (the plate's silhouette: 0.12 px ASE, its worst sample 2.4 px, its depths
    4.5 mm) by more than that error changes near the target (0.03 px); its servo cell
    terminates within the rendered sensor's 4 px; the cable's DoF cell has a roll error.
    The supersampled sub-pixel camera's contour changes less (0.009 against 0.037 px,
    measured over 12 poses: one pose decides nothing, so only its presence is checked)."""
    assert main(["camera_errors", "cable_dofs", "--output", str(tmp_path), *QUICK]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())
    pixel, fine = numbers["camera_errors"]["scenes"].values()
    assert {pixel["sensing"], fine["sensing"]} == {"pixel", "2x2, sub-pixel, inward"}
    plate = pixel
    assert plate["scene"] == "plate_6dof" and plate["poses"] == 1
    assert 0.0 < plate["median_change_px"] < plate["median_error_px"] / 2
    assert plate["median_largest_error_px"] > 5 * plate["median_error_px"]
    assert plate["median_depth_error_mm"] > 1.0
    # The plate's top face along the camera's rays: the window's nearest depth is millimetres
    # in front (3.9 mm measured), the inward reading on it (0.01 mm).
    assert fine["median_surface_depth_error_mm"] < 0.5 < plate["median_surface_depth_error_mm"]
    (servo,) = numbers["camera_errors"]["servo"].values()
    assert servo["scene"] == "plate_6dof" and servo["bound_px"] == 4.0 and servo["runs"] == 1
    (cable,) = numbers["cable_dofs"]["cells"].values()
    assert cable["dofs"] == "all six" and cable["median_roll_error_mrad"] is not None
    report = (tmp_path / "report.md").read_text()
    assert "| plate_6dof | arm | rgbd | pixel |" in report and "## The cable in space" in report
    assert fine["median_change_px"] > 0.0


@pytest.mark.slow
def test_the_python_share_of_a_loop_is_a_fraction_and_the_plant_dominates():
    """benchmarks.servo_step's profile of a projected box run: our Python is part of the
    loop, not all of it (measured: 24 % for the box on the gantry)."""
    from benchmarks.servo_step import python_share
    from diagrams.overrides import Override
    from diagrams.scenario import load_scenario

    scenario = load_scenario("box", [Override.set(text) for text in (
        "max_iterations=20", "post_termination_iterations=20",
        "servo.hold_on_convergence=false", "servo.termination=paper")])
    assert 0.02 < python_share(scenario) < 0.8


@pytest.mark.slow
def test_the_termination_and_cable_occlusion_experiments_run_and_report(tmp_path):
    """Quick versions of issue 27's later experiments: each cell carries the setting it
    ran with; the cable with the detection and nothing in front finds nothing hidden."""
    assert main(["ase_thresholds", "anti_windup", "spatial_thresholds", "cable_occlusions",
                 "--output", str(tmp_path), *QUICK]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())
    (threshold,) = numbers["ase_thresholds"]["cells"].values()
    assert threshold["threshold_px"] == 0.03 and len(threshold["rows"]) == 1
    (lead,) = numbers["anti_windup"]["cells"].values()
    assert (lead["threshold_px"], lead["max_lead"]) == (0.1, 0.3)
    (deformable,) = numbers["spatial_thresholds"]["cells"].values()
    assert deformable["scene"] == "cable_3d" and deformable["threshold_px"] == 0.3
    assert deformable["rows"][0]["final_shape_error_mm"] is not None
    (cable,) = numbers["cable_occlusions"]["cells"].values()
    assert cable["scene"] == "cable" and cable["fraction"] == 0.0
    assert cable["rows"][0]["occlusion"]["max_hidden_fraction"] == 0.0
    report = (tmp_path / "report.md").read_text()
    for title in ("## The ASE threshold and the sensing's floor", "## Anti-windup",
                  "## The ASE threshold on the deformables in space",
                  "## A cable behind a bar"):
        assert title in report
