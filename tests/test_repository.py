"""Repository hygiene: lint, and the README's commands are the ones CI runs."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_is_clean():
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.skip("ruff is not installed (pip install -e '.[test]')")
    result = subprocess.run([ruff, "check", str(ROOT)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    commands = re.findall(r"^\s*(python3 -m venv .*)$", readme, flags=re.MULTILINE)
    assert len(commands) == 2, "README must have exactly two set-up commands"
    assert commands[1].strip() in ci, "CI must run the README's test command"
    assert "diagrams.simulate" in commands[0]


def test_ci_runs_the_default_suite_under_a_second_blas_kernel_too():
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^\s*OPENBLAS_CORETYPE=\w+ \.venv/bin/python -m pytest", ci, re.MULTILINE)


SCRIPTS = ("diagrams.simulate", "diagrams.track", "diagrams.arm_models", "benchmarks.reproduce",
           "benchmarks.tables", "benchmarks.servo_step", "benchmarks.target_sweep",
           "benchmarks.vision_accuracy", "benchmarks.real_images", "benchmarks.sponge_mesh",
           "benchmarks.readme_figure", "benchmarks.planar_reference")


@pytest.mark.parametrize("name", SCRIPTS)
def test_every_script_helps_in_whole_sentences(name, capsys):
    """``--help`` exits 0 and its description is a whole sentence (a docstring's first
    line alone can stop mid-sentence); a script that does not servo offers no servo flags."""
    import importlib

    with pytest.raises(SystemExit) as stop:
        importlib.import_module(name).main(["--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    usage, description = text.split("\n\n")[:2]
    assert usage.startswith(f"usage: python -m {name}")
    assert description.rstrip().endswith((".", ")")), description
    if name == "diagrams.track":
        assert "--profile" not in text and "--control" not in text
