"""Contour servoing for Drake, under one import path in a clone and installed.

User code imports ``contour_servo.diagrams.run``, ``contour_servo.systems.servo_config``
and so on, the same lines in a clone of the repository and with the wheel installed. A
wheel puts the packages themselves under ``contour_servo/`` (``setup.py``, which replaces
this file). In a clone the packages are the repository's folders (``systems``,
``diagrams``, ``benchmarks``: ``python -m diagrams.simulate``), and this package makes
``contour_servo.X`` the module ``X`` itself, not a second copy of it (one ``ServoStatus``,
one ``Scenario``), and runs ``python -m contour_servo.X`` as ``python -m X``.
"""

import importlib
import importlib.abc
import importlib.util
import sys

#: The clone's packages that ``contour_servo.`` names.
PACKAGES = ("systems", "diagrams", "benchmarks")


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """``contour_servo.X.Y`` is the module ``X.Y``, imported under its own name."""

    @staticmethod
    def _real(fullname: str) -> str | None:
        prefix, _, name = fullname.partition(".")
        return name if prefix == __name__ and name.split(".")[0] in PACKAGES else None

    def find_spec(self, fullname, path=None, target=None):
        del path, target
        name = self._real(fullname)
        real = None if name is None else importlib.util.find_spec(name)
        if real is None:
            return None
        return importlib.util.spec_from_loader(
            fullname, self, is_package=real.submodule_search_locations is not None)

    def create_module(self, spec):
        return importlib.import_module(self._real(spec.name))

    def exec_module(self, module):
        """Nothing: the module ran when it was imported under its own name."""

    def get_code(self, fullname):
        """The module's code (``python -m contour_servo.diagrams.simulate``)."""
        real = importlib.util.find_spec(self._real(fullname))
        return real.loader.get_code(real.name)


if not any(isinstance(finder, _Alias) for finder in sys.meta_path):
    sys.meta_path.insert(0, _Alias())
