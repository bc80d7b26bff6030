"""Fuzzing the scenario schema and the script's flags (hypothesis): every input ends in a
clean exit 2 with one line on stderr, or a valid run (here, ``--check``: loaded, validated,
its cost estimated, nothing simulated). Never a traceback, a hang or a crash deep in
numpy. The default suite runs a bounded number of examples; ``-m slow`` many more."""

import contextlib
import io
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from diagrams.simulate import main

KEYS = ("servo.gain", "servo.window_size", "servo.num_features", "servo.num_samples",
        "servo.period", "servo.latency", "servo.tikhonov", "servo.excitation",
        "servo.step_policy", "servo.termination", "servo.control", "servo.lost_frames",
        "servo.local_target_threshold", "servo.adaptive_gain_max", "object.length",
        "object.mass", "object.grasp_point", "object.num_segments", "object.cells",
        "object.youngs_modulus", "robot.natural_frequency", "robot.base_position",
        "robot.position_gains", "camera.width", "camera.height", "camera.position",
        "camera.horizontal_fov_deg", "plant.time_step", "workspace.lower", "workspace.upper",
        "target_offset", "initial_pose", "max_iterations", "contour_noise_px", "settle_time",
        "profile", "method", "sensor", "robot", "object", "nonsense.key", "servo.nonsense",
        "servo.motion_dimension", "servo.contour", "servo.depth_weight", "workspace.max_tilt",
        "workspace.yaw_lower", "estimator_pose")
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**30, max_value=10**30),
    st.sampled_from([0, 1, -1, 1e308, -1e308, 1e-308, 3, 5, 50, 0.01, 0.5]))
WORDS = st.sampled_from(["paper", "robust", "adaptive", "constant", "normalized", "!Gantry {}",
                         "!Arm {}", "!Cable {}", "!Sponge {}", "!Box {}", "!Rendered {}", "null",
                         "[", "{a: 1}", "''", "[1, 2]", "[1, 2, 3]", "[0, 0, 0, 0]", "yes",
                         "pca-direct", "moments", "rgbd", "2d", "6", "[0, 0, 0.1, 0, 0, 0]"])


def _yaml(value) -> str:
    if isinstance(value, float):
        return ".nan" if math.isnan(value) else (".inf" if value == math.inf else
                                                 "-.inf" if value == -math.inf else repr(value))
    if isinstance(value, list):
        return "[" + ", ".join(_yaml(v) for v in value) + "]"
    return str(value)


VALUES = st.one_of(NUMBERS, WORDS, st.lists(NUMBERS, max_size=4))
FLAGS = st.lists(st.one_of(
    st.tuples(st.just("--set"), st.builds(lambda k, v: f"{k}={_yaml(v)}", st.sampled_from(KEYS),
                                          VALUES)),
    st.tuples(st.sampled_from(["--gain", "--contour-noise", "--excitation", "--max-iterations",
                               "--seed", "--recoveries"]), NUMBERS.map(str)),
    st.tuples(st.just("--fault"), st.sampled_from(
        ["nan:0.1", "stale:1e9", "nudge:1e308@0", "freeze@-1", "garbage:2", "lose@5",
         "repeat", "stale:2", "nan-points:0", "bogus:1"])),
    st.tuples(st.just("--scenario"), st.sampled_from(["box", "cable", "sponge", "box_arm",
                                                      "box_arm_lcm", "plate_6dof", "nope"])),
    st.tuples(st.just("--contour"), st.sampled_from(["2d", "rgbd", "3d"])),
    st.tuples(st.just("--target-offset"), st.lists(NUMBERS.map(str), min_size=3, max_size=6)
              .map(" ".join)),
), max_size=5)


def _check(tmp_path, flags) -> None:
    argv = ["--check", "--output", str(tmp_path / "out")]
    for flag, value in flags:
        argv += [flag, *value.split(" ")] if flag == "--target-offset" else [flag, value]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as done:
            code = done.code
    lines = err.getvalue().strip().splitlines()
    assert code in (0, 2), (argv, code, err.getvalue())
    if code == 2:
        assert len(lines) == 1 and "Traceback" not in err.getvalue(), (argv, lines)


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flags=FLAGS)
def test_any_flags_end_in_one_line_or_a_valid_check(tmp_path, flags):
    _check(tmp_path, flags)


@pytest.mark.slow
@settings(max_examples=600, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flags=FLAGS)
def test_many_flags_end_in_one_line_or_a_valid_check(tmp_path, flags):
    _check(tmp_path, flags)
