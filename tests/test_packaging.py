"""A wheel works, not only a checkout: built, installed into a fresh venv, every shipped
scenario's station built and an arm scenario run from a folder outside the repository
(slow: it installs drake into the venv)."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_namespaces_the_project_imports():
    """The build rewrites the project's own absolute imports, and only those."""
    sys.path.insert(0, str(ROOT))
    try:
        from setup import namespaced
    finally:
        sys.path.remove(str(ROOT))
    source = ("from systems.pca_feature import project\nimport diagrams.run\n"
              "    from benchmarks.cluster import run_cases\nfrom systemsx import y\n"
              "from pydrake.systems.framework import LeafSystem\n"
              'prog = "python -m diagrams.simulate"\n')
    assert namespaced(source) == (
        "from contour_servo.systems.pca_feature import project\n"
        "import contour_servo.diagrams.run\n"
        "    from contour_servo.benchmarks.cluster import run_cases\nfrom systemsx import y\n"
        "from pydrake.systems.framework import LeafSystem\n"
        'prog = "python -m contour_servo.diagrams.simulate"\n')


def test_user_code_imports_contour_servo_in_a_clone_too(tmp_path):
    """In a clone ``contour_servo.X`` is the module ``X`` itself (one class per name), and
    ``python -m contour_servo.X`` runs the script ``X`` from any folder."""
    import contour_servo.diagrams.run
    import contour_servo.systems.servo_controller
    import diagrams.run
    import systems.servo_controller

    assert contour_servo.diagrams.run is diagrams.run
    assert contour_servo.systems.servo_controller.ServoStatus is \
        systems.servo_controller.ServoStatus
    from contour_servo.benchmarks.experiments import common

    assert common.__name__ == "benchmarks.experiments.common"
    with pytest.raises(ModuleNotFoundError):
        import contour_servo.nothing_of_ours  # noqa: F401
    shown = subprocess.run([sys.executable, "-m", "contour_servo.diagrams.simulate", "--help"],
                           cwd=tmp_path, capture_output=True, text=True, check=True)
    assert shown.stdout.startswith("usage: python -m diagrams.simulate")


#: Run by the installed interpreter: every scenario the wheel ships, found through the
#: package, loaded and its station built (models and meshes found as package data).
EVERY_SCENARIO = """
from importlib.resources import files
from contour_servo.diagrams.scenario import load_scenario
from contour_servo.diagrams.station import make_station
names = sorted(p.name[:-5] for p in files("contour_servo.diagrams").joinpath("scenarios")
               .iterdir() if p.name.endswith(".yaml"))
for name in names:
    make_station(load_scenario(name)).create_context(0)
print(len(names))
"""


@pytest.mark.slow
def test_the_wheel_runs_every_scenario_from_another_folder(tmp_path):
    wheels, venv, elsewhere = tmp_path / "wheels", tmp_path / "venv", tmp_path / "elsewhere"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels),
                    str(ROOT)], check=True, cwd=tmp_path)
    (wheel,) = wheels.glob("contour_servo-*.whl")
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", str(wheel)], check=True)
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], check=True, capture_output=True, text=True)
    installed = {path.name for path in Path(site.stdout.strip()).iterdir()}
    assert "contour_servo" in installed
    assert not installed & {"systems", "diagrams", "benchmarks", "models"}  # no generic names
    elsewhere.mkdir()
    built = subprocess.run([str(python), "-c", EVERY_SCENARIO], check=True, cwd=elsewhere,
                           capture_output=True, text=True)
    shipped = list((ROOT / "diagrams" / "scenarios").glob("*.yaml"))
    assert int(built.stdout.split()[-1]) == len(shipped) > 10
    metadata = next(Path(site.stdout.strip()).glob("contour_servo-*.dist-info"))
    assert (metadata / "top_level.txt").read_text().split() == ["contour_servo"]
    readme = (ROOT / "README.md").read_text()
    (example,) = re.findall(r"```python\n(.*?)```", readme, re.S)
    ran = subprocess.run([str(python), "-c", example + "\nprint(result['status'])"],
                         cwd=elsewhere, capture_output=True, text=True, check=True)
    assert ran.stdout.split()[-1] == "converged"  # the README's user code, as installed
    tables = subprocess.run([str(python), "-m", "contour_servo.benchmarks.tables", "--check"],
                            cwd=elsewhere, capture_output=True, text=True)
    assert tables.returncode == 2 and tables.stderr.count("\n") == 1
    assert "installed package" in tables.stderr and "Traceback" not in tables.stderr
    subprocess.run([str(python), "-m", "contour_servo.diagrams.simulate", "--scenario",
                    "box_arm", "--target-offset", "0.03", "0.02", "0.1", "--seed", "1",
                    "--output", "out", "--quiet", "--max-iterations", "40"],
                   check=True, cwd=elsewhere)
    result = json.loads((elsewhere / "out" / "result.json").read_text())
    assert result["robot"] == "arm" and result["iterations"] > 5
