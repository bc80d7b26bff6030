"""The reproduction report runs (reduced) and its numbers are what the paper's method
predicts, so it cannot silently rot."""

import json

import pytest

from benchmarks.reproduce import main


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
