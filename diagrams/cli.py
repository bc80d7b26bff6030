"""What the command-line scripts share."""

import argparse
import math
import os
import re
import sys
import tempfile
from pathlib import Path

from diagrams.overrides import Override

#: argparse's test for "a negative number, not a flag", with scientific notation
#: (-4e-2): its own takes only -4 and -0.04.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def description(doc: str) -> str:
    """A script's ``--help`` description: the first paragraph of its docstring, whole
    (its first line alone may stop mid-sentence)."""
    return " ".join(doc.strip().split("\n\n")[0].split())


class OneLineErrorParser(argparse.ArgumentParser):
    """argparse that reports bad input as one line and exit code 2, and reads negative
    numbers in scientific notation as numbers."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {' '.join(str(message).split())}\n")


def add_scenario_arguments(parser: argparse.ArgumentParser, servo: bool = True) -> None:
    """``--profile`` and ``--control`` (a script that servos: ``servo``), and ``--set
    KEY.PATH=VALUE`` and ``--scenario-text YAML`` (both repeatable), laid over the scenario
    after the script's other flags, in the order given (``--set`` last)."""
    from diagrams.profiles import PROFILES
    from systems.servo_config import CONTROLS

    if servo:
        parser.add_argument("--profile", choices=PROFILES, default=None,
                            help="default (ours) or paper: everything the paper does and "
                                 "nothing beyond it (alpha 0.01 constant, its termination "
                                 "rule, no recovery, Psi as written, no motion limit: "
                                 "docs/design.md); the other flags still override it "
                                 "(default: the scenario's)")
        parser.add_argument("--control", choices=CONTROLS, default=None,
                            help="our methods' control law: proportional (dr = -alpha G (s - "
                                 "s*)) or normalized (its direction times alpha x the object "
                                 "length, as the paper's comparisons; the baselines always) "
                                 "(default: the scenario's, proportional)")
    parser.add_argument("--scenario-text", action="append", default=[], metavar="YAML",
                        help="a YAML mapping laid over the scenario, as a scenario file's "
                             "base: overlay is (e.g. 'servo: {gain: 0.1}'; repeatable)")
    parser.add_argument("--check", action="store_true",
                        help="load and validate everything, print the resolved scenario, "
                             "what was laid over it and the run's estimated cost, simulate "
                             "nothing (exit 0 if it would run)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                        dest="set_values",
                        help="one scenario value (YAML), e.g. servo.gain=0.1, "
                             "robot.base_yaw=0.2, 'robot=!Gantry {}' (repeatable; after "
                             "--scenario-text)")


def print_check(scenario, applied=()) -> None:
    """``--check``'s report: the resolved scenario (YAML), the overrides, the cost."""
    from pydrake.common.yaml import yaml_dump_typed

    print(f"# scenario {scenario.name}, resolved ({len(applied)} overrides)")
    for origin in applied:
        print(f"#   {origin}")
    print(yaml_dump_typed(scenario), end="")
    print("# estimated cost: " + ", ".join(f"{key} {value}"
                                           for key, value in scenario.cost().items()))


#: Flags that are sugar for ``--set``: (argparse dest, scenario key).
FLAG_KEYS = (("profile", "profile"), ("method", "method"), ("gain", "servo.gain"),
             ("contour_noise", "contour_noise_px"), ("excitation", "servo.excitation"),
             ("estimator_pose", "estimator_pose"), ("tracking", "sensor.tracking"),
             ("max_iterations", "max_iterations"), ("termination", "servo.termination"),
             ("step_policy", "servo.step_policy"), ("control", "servo.control"),
             ("recoveries", "servo.recoveries"), ("contour", "servo.contour"),
             ("target_offset", "target_offset"))


def scenario_overrides(args: argparse.Namespace) -> list[Override]:
    """The overrides of a script's flags (those it has, as sugar for ``--set``), then
    its ``--scenario-text`` and ``--set`` values; a ValueError for a malformed one."""
    overrides = []
    for dest, key in FLAG_KEYS:
        value = getattr(args, dest, None)
        if value is None:
            continue
        flag = "--" + dest.replace("_", "-")
        shown = " ".join(map(str, value)) if isinstance(value, list | tuple) else value
        text = f"[{', '.join(map(repr, value))}]" if isinstance(value, list | tuple) else (
            repr(value) if isinstance(value, float) else str(value))
        overrides.append(Override.set(f"{key}={text}", f"{flag} {shown}"))
    overrides += [Override.text(text) for text in getattr(args, "scenario_text", [])]
    overrides += [Override.set(text) for text in getattr(args, "set_values", [])]
    return overrides


def show_progress(quiet: bool) -> bool:
    """Progress bars only on a terminal (a log file would get a carriage return per
    update) and not with ``--quiet``."""
    return not quiet and sys.stderr.isatty()


#: The largest seed: Drake's random generators and numpy's seed sequences take 32 bits.
MAX_SEED = 2**32 - 1


def count(minimum: int = 0, maximum: int = 10**9):
    """argparse type: a whole number in [``minimum``, ``maximum``] (the message names the
    bound)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if not minimum <= value <= maximum:
            raise argparse.ArgumentTypeError(f"must be in [{minimum}, {maximum}], got {value}")
        return value
    return parse


def finite(text: str) -> float:
    """argparse type: a finite number (not nan, not inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


def path_text(text: str) -> Path:
    """argparse type: a non-empty path (an empty one would silently mean '.') whose names
    the file system can hold (255 bytes each, 4096 in all)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    if len(os.fsencode(text)) > 4096 or any(len(os.fsencode(part)) > 255
                                             for part in Path(text).parts):
        raise argparse.ArgumentTypeError("a name longer than the file system allows (255 "
                                         "bytes a name, 4096 a path)")
    return Path(text)


def writable_directory(path: Path, flag: str, create: bool = True) -> Path:
    """Create ``path`` (and parents) if needed and prove it writable, before a run: a
    ValueError naming ``flag`` otherwise. Without ``create``, only check that it is, or
    could be made, a writable folder (nothing is created)."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path} exists and is not a directory")
    if not create:
        existing = next(parent for parent in (path, *path.absolute().parents)
                        if parent.exists())
        if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
            raise ValueError(f"{flag} {path}: cannot write there ({existing} is not a "
                             "writable folder)")
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError as error:
        raise ValueError(f"{flag} {path}: cannot write there "
                         f"({error.strerror or error})") from None
    return path


def writable_file(path: Path, flag: str, create: bool = True) -> Path:
    """The file ``path`` can be written (its folder is writable, it is not a folder)."""
    if path.is_dir():
        raise ValueError(f"{flag} {path} must name a file, not a directory")
    writable_directory(path.parent if str(path.parent) else Path("."), flag, create)
    return path
