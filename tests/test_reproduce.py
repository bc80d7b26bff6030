"""The reproduction report runs (reduced) and its numbers are what the paper's method
predicts, so it cannot silently rot."""

import json

import numpy as np
import pytest

from benchmarks.reproduce import main


@pytest.mark.slow
def test_large_motions_stay_reachable_and_need_more_components(tmp_path):
    from benchmarks.experiments.features import large_motions

    start, clamp = np.array([0.0, 0.1, 0.0]), np.array([0.25, -0.25])
    motions = large_motions(np.random.default_rng(0), 20, start, clamp, 0.5)
    assert np.all(np.abs(motions[:, 2]) <= np.pi / 2)
    assert np.all(np.abs(motions[:, :2]) <= 0.53)
    assert np.all(np.linalg.norm(start[:2] + motions[:, :2] - clamp, axis=1) < 0.45)
    assert main(["explained_variance_large", "--output", str(tmp_path), "--quick",
                 "--quiet"]) == 0
    (upsilon,) = json.loads((tmp_path / "results.json").read_text())[
        "explained_variance_large"]["upsilon"]
    assert upsilon[0] == 0 and np.all(np.diff(upsilon) >= 0)
    assert upsilon[1] < 0.95  # large motions are not one-dimensional


def test_quick_explained_variance_report(tmp_path):
    assert main(["explained_variance_small", "--output", str(tmp_path), "--quick",
                 "--quiet"]) == 0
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
    assert main(["rigid_feature_correlation", "--output", str(tmp_path), "--quiet"]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())["rigid_feature_correlation"]
    centre = np.abs(np.array(numbers["held at its centre"]))
    assert np.all(centre.max(axis=1) > 0.9)
    assert sorted(np.argmax(centre, axis=1)) == [0, 1, 2]  # one parameter per feature


@pytest.mark.slow
def test_receding_horizon_predicts_better_than_broyden_over_a_run(tmp_path):
    """The paper (Fig. RH_Brod): over a long run the receding horizon outperforms all
    three Broyden gains, since Broyden accumulates estimates made in old bases. Measured
    on the full 300-iteration cable run (total RMS of s1..s3): receding horizon 1.42 px,
    Broyden beta = 0.1 / 0.5 / 1: 2.08 / 3.13 / 5.27 (worse the more it trusts the latest
    step). Over the first 40 iterations alone it does not hold (3.7 vs 1.8-2.4): the claim
    is about the long term."""
    assert main(["receding_horizon_vs_broyden", "--output", str(tmp_path), "--quiet"]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())["receding_horizon_vs_broyden"]
    total = {name: sum(v) for name, v in numbers["rms_prediction_error_px"].items()}
    assert set(total) == {"receding horizon", "Broyden beta=0.1", "Broyden beta=0.5",
                          "Broyden beta=1.0"}
    broyden = [total[f"Broyden beta={b}"] for b in ("0.1", "0.5", "1.0")]
    assert total["receding horizon"] < min(broyden)
    assert broyden == sorted(broyden)
    assert (tmp_path / "receding_horizon_vs_broyden.png").stat().st_size > 10_000


@pytest.mark.slow
def test_method_comparisons_keep_the_measured_ordering(tmp_path):
    """Quick version (60 iterations): the measured ordering of the full runs (iterations
    to termination: cable fourier 59 < pca-direct 149 < pca-inverse 378; box moments
    27 / 39 < pca-direct 115 / 152 < pca-inverse 410 / 437) shows as the first to
    terminate and the lower ASE at the cap. With the paper's noise, alpha 0.1 gets far
    lower than alpha 0.01 (which stalls at 4.4 px in the full run)."""
    assert main(["cable_methods", "box_methods", "--output", str(tmp_path), "--quick",
                 "--quiet"]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())
    cable, box = numbers["cable_methods"], numbers["box_methods"]
    assert len(cable) == 7 and len(box) == 6

    def final(runs, label):
        return runs[label]["final_ase"]

    assert cable["fourier"]["status"] == "converged"
    assert final(cable, "fourier") < final(cable, "pca-direct") < final(cable, "pca-inverse")
    assert cable["fourier, noise 0.01 L"]["status"] == "converged"
    assert final(cable, "pca-inverse, noise 0.01 L, alpha 0.1") < \
        0.5 * final(cable, "pca-inverse, noise 0.01 L")
    for target in ("target A", "target B"):
        assert box[f"{target}, moments"]["status"] == "converged"
        assert final(box, f"{target}, moments") < final(box, f"{target}, pca-direct") < \
            final(box, f"{target}, pca-inverse")
    report = (tmp_path / "report.md").read_text()
    assert "| fourier |" in report and "| target B, moments |" in report


@pytest.mark.slow
def test_target_sweeps_report_success_rate_and_percentiles(tmp_path):
    assert main(["target_sweeps", "--output", str(tmp_path), "--quick", "--quiet"]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())["target_sweeps"]
    (cell,) = numbers.values()
    assert cell["runs"] == 1 and len(cell["rows"]) == 1
    # The 50-target sweep's box / projected / pca-inverse: 50/50, median 396, p90 470.
    assert cell["successes"] == 1 and cell["success_rate"] == 1.0
    assert 300 < cell["median_iterations"] == cell["p90_iterations"] < 500
    assert "| box | projected | pca-inverse |" in (tmp_path / "report.md").read_text()


def test_unreachable_target_is_reported_as_stalled(tmp_path):
    assert main(["cable_unreachable", "--output", str(tmp_path), "--quick", "--quiet"]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())["cable_unreachable"]
    assert numbers["pca-inverse"]["status"] == "stalled"
    assert numbers["lowest_ase"] > 1.0


@pytest.mark.slow
def test_sponge_experiments_run_and_report(tmp_path):
    assert main(["sponge_targets", "move_and_shape", "--output", str(tmp_path), "--quick",
                 "--quiet"]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())
    cell = numbers["sponge_targets"]["gantry, projected"]
    (row,) = cell["rows"]
    assert row["frames"] == 40 or row["converged"]
    # A servo iteration of the FEM sponge costs more than the rigid box's.
    assert cell["iteration_ms"] > numbers["sponge_targets"]["box_iteration_ms"]
    (case,) = numbers["move_and_shape"].values()
    assert case["ase"][-1] < case["ase"][0] and case["contact_deformation_px"] >= 0.0
    assert (tmp_path / "move_and_shape.png").stat().st_size > 5_000
