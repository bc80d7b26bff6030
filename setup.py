"""The wheel's layout (the project's metadata is in pyproject.toml).

In a clone the repository's folders are the packages (``systems``, ``diagrams``,
``benchmarks``; ``pip install -e .`` maps them as they are, and ``contour_servo/`` aliases
them under the wheel's names, so user code imports the same lines in both). A wheel
installs them under one import namespace instead, ``contour_servo.systems``,
``contour_servo.diagrams``, ``contour_servo.benchmarks``, with the arm models beside them
(``contour_servo/models``) and the scenarios as package data, so that it neither puts
generic top-level names into site-packages nor depends on the folder it runs from.
``BuildPy`` moves the built packages under ``contour_servo/`` and rewrites the project's own
absolute imports to that namespace (the way vendoring tools do), nothing else;
docs/design.md "Packaging".
"""

import re
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

NAMESPACE = "contour_servo"
PACKAGES = ("systems", "diagrams", "benchmarks")
_IMPORT = re.compile(rf"^(\s*)(from|import) ({'|'.join(PACKAGES)})\b", re.MULTILINE)
_SCRIPT = re.compile(rf"python -m ({'|'.join(PACKAGES)})\.")


def namespaced(source: str) -> str:
    """``source`` with the project's absolute imports (and ``python -m`` lines) under the
    namespace."""
    source = _IMPORT.sub(rf"\1\2 {NAMESPACE}.\3", source)
    return _SCRIPT.sub(rf"python -m {NAMESPACE}.\1.", source)


class BuildPy(build_py):
    """build_py, then (for a wheel, not an editable install) the packages moved under the
    namespace with their imports rewritten, and the arm models copied beside them."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        root = Path(self.build_lib)
        target = root / NAMESPACE
        target.mkdir(exist_ok=True)
        (target / "__init__.py").write_text(
            '"""Contour servoing for Drake: ``contour_servo.diagrams.simulate`` runs a scenario; '
            'see the project\'s README."""\n')
        for package in PACKAGES:
            if (target / package).exists():
                shutil.rmtree(target / package)
            shutil.move(str(root / package), str(target / package))
            for path in (target / package).rglob("*.py"):
                path.write_text(namespaced(path.read_text()))
        models = target / "models"
        models.mkdir(exist_ok=True)
        for sdf in Path("models").glob("*.sdf"):
            shutil.copy2(sdf, models / sdf.name)


def bdist_wheel_command():
    """bdist_wheel whose metadata names the one top-level package the wheel installs
    (setuptools lists the clone's folders in ``top_level.txt``, from ``packages``);
    imported here, by the build (setuptools >= 70.1), not by the tests' ``namespaced``."""
    from setuptools.command.bdist_wheel import bdist_wheel

    class BdistWheel(bdist_wheel):
        def egg2dist(self, egginfo_path, distinfo_path):
            super().egg2dist(egginfo_path, distinfo_path)
            (Path(distinfo_path) / "top_level.txt").write_text(f"{NAMESPACE}\n")

    return BdistWheel


if __name__ == "__main__":  # setuptools runs it so; the tests import namespaced()
    setup(cmdclass={"build_py": BuildPy, "bdist_wheel": bdist_wheel_command()})
