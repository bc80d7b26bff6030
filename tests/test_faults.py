"""Faults: the frame gate, the robust termination, fault injection, truthful results,
results never lost, one-line errors (issue 12)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from diagrams.overrides import Override
from diagrams.results import write_json_atomically
from diagrams.run import RunInterrupted, run
from diagrams.scenario import load_scenario
from systems.fault_injector import Fault, FaultInjector, inject
from systems.frame_gate import FrameGate, FrameVerdict
from systems.servo_config import ServoConfig
from systems.servo_controller import ServoStatus
from systems.termination import robust_termination_met, termination_met
from tests.conftest import advance_periodic

K = 50
TARGET = np.linspace(100.0, 300.0, 2 * K)


def gate_after(frames, config=None):
    """A gate fed ``frames`` one per period; returns (gate, context) at the last one."""
    gate = FrameGate(config or ServoConfig())
    context = gate.CreateDefaultContext()
    gate.get_target_contour_input_port().FixValue(context, TARGET)
    for j, frame in enumerate(frames):
        gate.get_contour_input_port().FixValue(context, frame)
        if j < len(frames) - 1:
            advance_periodic(gate, context)
    return gate, context


def test_the_gate_passes_new_frames_and_withholds_missing_repeated_and_outlier_ones():
    a, b = TARGET + 3.0, TARGET + 2.5  # ASE 0.3 px, 0.25 px
    garbage = TARGET + 200.0  # ASE 20 px: far above 2 x 0.3 + 2 px
    for frames, verdict in (([a, b], FrameVerdict.NEW), ([a, a], FrameVerdict.DUPLICATE),
                            ([a, np.full(2 * K, np.nan)], FrameVerdict.MISSING),
                            ([a, b, garbage], FrameVerdict.OUTLIER)):
        gate, context = gate_after(frames)
        assert gate.verdict(context) == verdict
        out = gate.get_contour_output_port().Eval(context)
        if verdict == FrameVerdict.NEW:
            np.testing.assert_array_equal(out, frames[-1])
        else:
            assert np.all(np.isnan(out))


def test_outliers_in_a_row_are_a_new_level_and_the_paper_loop_gates_nothing():
    """After outlier_run outliers in a row the scene changed (a nudged camera): the next
    one is passed on, else the servo would hold forever. termination: paper passes
    every finite frame, repeated or not (the paper's loop), and still says a repeat."""
    far = [TARGET + 200.0 + j for j in range(4)]
    gate, context = gate_after([TARGET + 3.0, *far[:3]])
    assert gate.verdict(context) == FrameVerdict.OUTLIER
    gate, context = gate_after([TARGET + 3.0, *far])
    assert gate.verdict(context) == FrameVerdict.NEW
    assert gate.counts(context)["outlier"] == 3
    paper = ServoConfig(termination="paper")
    for frames, verdict in (([TARGET, TARGET], FrameVerdict.DUPLICATE),
                            ([TARGET + 3.0, TARGET + 300.0], FrameVerdict.NEW)):
        gate, context = gate_after(frames, paper)
        assert gate.verdict(context) == verdict
        np.testing.assert_array_equal(gate.get_contour_output_port().Eval(context), frames[-1])


def test_one_frame_cannot_meet_the_robust_rule_but_meets_the_papers():
    """A repeated frame (ASE_{i+1} = ASE_i) meets the paper's rule; on a median of 3 it
    does not while the ASE still falls, and a glitch above the threshold fails the
    confirmation."""
    falling = np.array([0.98, 0.97, 0.96])
    assert termination_met(0.96, 0.96)
    assert not robust_termination_met(falling, 0.96)
    assert not robust_termination_met(falling, 0.95)
    assert not robust_termination_met(falling, 17.2)  # the median rose, but it is a glitch
    assert robust_termination_met(np.array([0.5, 0.4, 0.41]), 0.42)  # it stopped falling
    assert not robust_termination_met(np.array([np.nan, 0.4, 0.41]), 0.42)  # not filled


def test_fault_specs_parse_or_say_what_is_wrong_in_one_line():
    assert Fault.parse("nudge:20@100") == Fault("nudge", 20.0, 100)
    assert str(Fault.parse("garbage:0.05")) == "garbage:0.05"
    assert str(Fault.parse("freeze@7")) == "freeze@7"
    for text, message in (("bogus", "expected one of"), ("nan:2", "probability"),
                          ("nudge:20", "nudge:PX@FRAME"), ("stale:1.5", "whole number"),
                          ("lose@x", "integer"), ("reverse:1", "reverse")):
        with pytest.raises(ValueError, match=message):
            Fault.parse(text)


def test_each_fault_changes_the_frame_as_it_says():
    c = np.arange(2.0 * K)
    past = np.vstack([c - 20.0, c - 10.0])  # two frames ago, one frame ago
    nan = np.full(2 * K, np.nan)

    def one(spec, frame=5, previous=c - 10.0, frozen=nan):
        return inject([Fault.parse(spec)], c, frame, past, previous, frozen, 0, (640, 480))

    assert np.all(np.isnan(one("nan:1"))) and np.array_equal(one("nan:0"), c)
    assert np.isnan(one("nan-points:3")).sum() == 6
    garbage = one("garbage:1").reshape(-1, 2)
    assert np.all((garbage >= 0) & (garbage <= (640, 480))) and not np.allclose(garbage, 0)
    np.testing.assert_array_equal(one("repeat:1"), c - 10.0)
    np.testing.assert_array_equal(one("stale:2"), c - 20.0)
    np.testing.assert_array_equal(one("nudge:20@5")[0::2], c[0::2] + 20.0)
    np.testing.assert_array_equal(one("nudge:20@6"), c)
    np.testing.assert_array_equal(one("freeze@4", frozen=c + 1.0), c + 1.0)
    assert np.all(np.isnan(one("lose@5"))) and np.array_equal(one("lose@6"), c)
    np.testing.assert_array_equal(one("reverse").reshape(-1, 2), c.reshape(-1, 2)[::-1])
    # Seeded: the same frame draws the same way, another frame differently.
    assert np.array_equal(one("garbage:1"), one("garbage:1"))
    assert not np.array_equal(one("garbage:1"), one("garbage:1", frame=6))


def test_the_injector_delays_and_freezes_through_its_context():
    injector = FaultInjector([Fault.parse("stale:1"), Fault.parse("freeze@2")], K,
                             (640, 480), 1.0 / 30.0, 0)
    context = injector.CreateDefaultContext()
    out = []
    for j in range(5):
        injector.get_contour_input_port().FixValue(context, np.full(2 * K, float(j)))
        out.append(injector.get_contour_output_port().Eval(context)[0])
        advance_periodic(injector, context)
    # stale:1 -> frame j shows j - 1 (nothing before the first); frozen from frame 2 on.
    assert np.isnan(out[0]) and out[1:] == [0.0, 1.0, 1.0, 1.0]


def test_results_are_strict_json_without_nan(tmp_path):
    write_json_atomically(tmp_path / "r.json", {"a": [1.0, float("nan")], "b": np.inf,
                                                "c": {"d": np.float64("nan")}})
    text = (tmp_path / "r.json").read_text()
    assert json.loads(text) == {"a": [1.0, None], "b": None, "c": {"d": None}}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary left


@pytest.fixture
def box():
    return load_scenario("box")


def test_a_contour_never_seen_is_lost_with_no_final_ase(box):
    result = run(box, seed=0, target_offset=(0.05, 0.03, 0.2), faults=[Fault.parse("lose@0")])
    assert result["status"] == "lost" and not result["converged"]
    assert result["final_ase"] is None and result["final_ase_iteration"] is None
    assert len(result["ase"]) == box.servo.lost_frames
    json.dumps(result, allow_nan=False)  # nothing a strict parser rejects
    assert result["faults"] == ["lose@0"]


def test_an_interrupted_run_keeps_its_result(box, monkeypatch):
    """Ctrl-C inside the simulation: RunInterrupted carries the result so far."""
    import diagrams.run as run_module

    def interrupt(*_):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "_debug_frame", interrupt)
    with pytest.raises(RunInterrupted) as stop:
        run(box, seed=0, target_offset=(0.05, 0.03, 0.2), debug_frames="unused",
            debug_every=1)
    assert stop.value.result["status"] == "interrupted"
    assert stop.value.result["scenario"] == "box"


def test_a_run_stopped_before_its_first_frame_still_has_a_result():
    """Ctrl-C before the first sampling instant: nothing logged, nothing decided; the
    result says so (no final pose) instead of failing on the empty logs."""
    from diagrams.results import summarize

    scenario = load_scenario("box")
    result = summarize(
        scenario_name="box", method="pca-inverse", seed=0, robot="gantry",
        sensor="projected", servo=scenario.servo, target_offset=np.zeros(3),
        target_pose=np.zeros(3), ase=np.zeros(0), status=np.zeros(0),
        commands=np.zeros((0, 3)), poses=np.zeros((0, 3)), termination_iteration=None,
        params={})
    assert result["iterations"] == 0 and result["final_ase"] is None
    assert np.all(np.isnan(result["final_pose"]))


def simulate(capsys, *args) -> tuple[int, str]:
    """The script in-process: (exit code, stderr)."""
    from diagrams.simulate import main

    with pytest.raises(SystemExit) as done:
        main(["--quiet", *args])
    return done.value.code, capsys.readouterr().err


def start_long_run(out: Path, frames: Path, *extra):
    """The script on a long run (the constant alpha = 0.01 on rendered contours stalls
    after hundreds of iterations), once it is servoing: its 11th debug frame staged."""
    import signal
    import time

    process = subprocess.Popen(
        [sys.executable, "-m", "diagrams.simulate", "--scenario", "box", "--sensor", "rendered",
         "--gain", "0.01", "--step-policy", "constant", "--output", str(out), "--debug-frames",
         str(frames), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        # A background shell starts jobs with SIGINT ignored, and a Python started so never
        # raises KeyboardInterrupt: restore it.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 90
    while time.time() < deadline and process.poll() is None and \
            not list(frames.glob(".staging-*/frame_00010.png")):
        time.sleep(0.05)
    assert process.poll() is None, "the run ended before it could be interrupted"
    return process


@pytest.mark.parametrize("signum", [  # one in the default suite (2 s each), all three slow
    "SIGTERM", pytest.param("SIGINT", marks=pytest.mark.slow),
    pytest.param("SIGHUP", marks=pytest.mark.slow)])
def test_a_signal_mid_run_writes_the_partial_result(tmp_path, signum):
    """Ctrl-C, SIGTERM or SIGHUP mid-run: status interrupted in result.json, exit 128 +
    the signal, one line naming it; the previous run's files replaced by the new set."""
    import signal

    out, frames = tmp_path / "out", tmp_path / "frames"
    out.mkdir()
    frames.mkdir()
    (out / "result.json").write_text('{"status": "converged"}')
    (frames / "frame_99999.png").write_bytes(b"old")
    process = start_long_run(out, frames)
    number = getattr(signal, signum)
    process.send_signal(number)
    _, stderr = process.communicate(timeout=60)
    stderr = stderr.decode()
    assert process.returncode == 128 + number, stderr
    reason = "Ctrl-C" if signum == "SIGINT" else signum
    last = stderr.strip().splitlines()[-1]
    assert last.startswith(f"python -m diagrams.simulate: interrupted ({reason}) at iteration")
    assert "Traceback" not in stderr
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "interrupted" and result["iterations"] > 10
    assert (out / "ase.png").is_file()
    written = sorted(path.name for path in frames.iterdir())
    assert written[0] == "frame_00000.png" and "frame_99999.png" not in written
    assert not list(out.glob(".staging-*")) and not list(frames.glob(".staging-*"))


@pytest.mark.slow  # a rendered run in a subprocess; the lock itself is tested in-process
def test_a_killed_run_leaves_the_previous_result_and_a_second_run_is_refused(tmp_path):
    """The previous run's files are replaced only by a complete new set: a run killed
    outright (no chance to write) leaves them; two runs on one folder: the second refuses
    with one line while the first holds the folder."""
    import signal

    out, frames = tmp_path / "out", tmp_path / "frames"
    out.mkdir()
    frames.mkdir()
    (out / "result.json").write_text('{"status": "converged"}')
    process = start_long_run(out, frames)
    second = subprocess.run([sys.executable, "-m", "diagrams.simulate", "--scenario", "box",
                             "--output", str(out)], capture_output=True, text=True)
    assert second.returncode == 2
    assert second.stderr.strip().endswith("choose another folder")
    assert len(second.stderr.strip().splitlines()) == 1
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    assert json.loads((out / "result.json").read_text()) == {"status": "converged"}


def test_signals_are_held_while_the_results_are_written():
    """A second Ctrl-C while the result is written: the write finishes, then the run ends
    as interrupted."""
    import signal

    from diagrams.outputs import Interrupted, held_signals

    done = []
    with pytest.raises(Interrupted) as stopped:
        with held_signals():
            os.kill(os.getpid(), signal.SIGINT)
            done.append(True)  # not interrupted here
    assert done == [True] and stopped.value.signum == signal.SIGINT


def test_the_replay_cannot_overwrite_the_results(tmp_path, capsys):
    from diagrams.simulate import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--scenario", "box", "--output", str(tmp_path), "--record",
              str(tmp_path / "result.json")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "give the replay another name" in err


@pytest.mark.parametrize("args, message", [
    (["--gain", "inf"], "--gain: must be finite"),
    (["--seed", "-1"], "--seed: must be in [0, 4294967295]"),
    (["--fault", "nan:2"], "probability"),
    (["--output", ""], "--output: must not be empty"),
    (["--output", "/proc/x"], "cannot write there"),
    (["--record", "/proc/x/replay.html"], "cannot write there"),
])
def test_bad_command_lines_are_one_line_errors_before_any_simulation(tmp_path, capsys, args,
                                                                    message):
    argv = ["--scenario", "box", "--max-iterations", "8"]
    if "--output" not in args:
        argv += ["--output", str(tmp_path / "out")]
    code, stderr = simulate(capsys, *argv, *args)
    assert code == 2 and len(stderr.strip().splitlines()) == 1 and message in stderr


@pytest.mark.parametrize("text, message", [
    ("servo: {gain: .inf}", "gain must be finite"),
    ("servo: 3", "is every section a mapping"),
    ("servo: {gain: 0.1", "not valid YAML"),
    ("servo: !!python/object/apply:os.system ['true']", "not valid YAML"),
    ("servo: {num_samples: 100000}", "servo.num_samples must be in \\[3, 2000\\]"),
    ("servo: {period: .inf}", "period must be finite"),
    ("settle_time: .inf", "settle_time must be in \\(0, 60\\]"),
    ("camera: {position: [0.5, 0, -0.5]}", "above the object's plane"),
    ("workspace: {lower: [.nan, -1, -3], upper: [1, 1, 3]}", "workspace"),
])
def test_bad_scenario_files_are_one_line_errors(tmp_path, text, message):
    path = tmp_path / "bad"  # no extension: still a scenario file
    path.write_text(f"base: box\n{text}\n")
    with pytest.raises((ValueError, FileNotFoundError), match=message) as error:
        load_scenario(str(path))
    assert "\n" not in str(error.value)


def test_an_output_that_cannot_be_written_is_refused_before_the_run(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    (tmp_path / "taken" / "result.json").mkdir(parents=True)
    for output, message in ((tmp_path / "file", "not a directory"),
                            (tmp_path / "taken", "result.json there is a directory")):
        code, stderr = simulate(capsys, "--scenario", "box", "--output", str(output))
        assert code == 2 and message in stderr


def test_a_folder_gone_or_a_full_disk_at_the_end_is_one_line_and_exit_1(tmp_path, capsys,
                                                                         monkeypatch):
    """The output folder deleted during the run, or the disk full when the results are
    written: one line naming the path, exit 1, no traceback; a full disk leaves the
    previous result in place (the new set is written beside it first)."""
    import errno
    import shutil

    import diagrams.outputs as outputs_module
    import diagrams.simulate as simulate_module

    args = ("--scenario", "box", "--max-iterations", "8", "--seed", "0")
    gone = tmp_path / "gone"

    def run_then_delete(*a, **k):
        result = run(*a, **k)
        shutil.rmtree(gone)
        return result

    monkeypatch.setattr(simulate_module, "run", run_then_delete)
    code, stderr = simulate(capsys, *args, "--output", str(gone))
    assert code == 1 and stderr.count("\n") == 1 and f"cannot write the results to {gone}" \
        in stderr and "No such file" in stderr
    monkeypatch.setattr(simulate_module, "run", run)
    full = tmp_path / "full"
    full.mkdir()
    (full / "result.json").write_text('{"previous": true}')

    def no_space(result, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(outputs_module, "plot_ase", no_space)
    code, stderr = simulate(capsys, *args, "--output", str(full))
    assert code == 1 and stderr.count("\n") == 1 and "No space left on device" in stderr
    assert json.loads((full / "result.json").read_text()) == {"previous": True}
    assert sorted(p.name for p in full.iterdir()) == ["result.json"]  # no lock file left


#: The fault matrix on the box (gantry, projected, pca-inverse, robust termination):
#: each fault's expected outcome, as measured (docs/results.md "Faults").
@pytest.mark.slow
def test_the_fault_matrix_is_truthful(tmp_path):
    """Every fault on the box, both rules, both step policies (the reproduction's
    ``fault_matrix``, reduced to the box): never converged unless the final ASE is below
    1 px and the pose within 3x the clean run's (a nudged camera judged in the image); a
    frozen or lost camera ends lost whenever the run had not converged before it."""
    from benchmarks.reproduce import main

    assert main(["fault_matrix", "--output", str(tmp_path), "--quick", "--quiet",
                 "--workers", "0"]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())["fault_matrix"]
    assert numbers["runs"] == 48 and numbers["truthful"] == 48
    for row in numbers["rows"]:
        if row["case"].startswith(("freeze at 30", "freeze at 60", "lose")):
            assert row["status"] == "lost", row
        if row["fault"] == "garbage:0.05" and row["rule"] == "paper's rule" and \
                row["policy"] == "constant":
            # The paper's rule alone was met on a garbage frame (it ended the run, not
            # converged); with the bound on the largest sample it is not met there at all.
            assert row["status"] in ("stalled", "max_iterations"), row
    assert "48 of 48 runs judged truthful." in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize("termination", ["robust", pytest.param("paper", marks=pytest.mark.slow)])
def test_a_frozen_camera_is_not_convergence(termination):
    """The issue's case: the box 3 cm from its target, the camera freezes while the
    constant alpha = 0.01 servo still moves (ASE 0.96 px): not at rest, not converged
    (both rules), but lost, the box where the camera froze."""
    settings = ["servo.step_policy=constant", f"servo.termination={termination}",
                "servo.recoveries=0"]
    scenario = load_scenario("box", [Override.set(text) for text in settings])
    result = run(scenario, seed=3, target_offset=(-0.04, 0.05, -0.15),
                 faults=[Fault.parse("freeze@95")])
    assert result["status"] == "lost" and not result["converged"]
    assert result["frames"]["duplicate"] >= scenario.servo.lost_frames


def test_a_servo_at_rest_is_told_from_a_frozen_camera():
    """The controller's planned image motion: a repeated frame after a step the camera
    resolves is a frozen camera (expects_change 1); after a step below the camera's
    resolution, or no step, it is rest (0)."""
    from tests.test_servo_controller import fixed_controller_context, make_controller

    for resolution, expected in ((0.0, 1.0), (1e3, 0.0)):
        controller = make_controller(camera_resolution_px=resolution)
        contour = np.linspace(100, 200, 100)
        context = fixed_controller_context(controller, contour, contour + 5.0, 6,
                                           ServoStatus.SERVOING, 1.0)
        controller.get_interaction_matrix_inverse_input_port().FixValue(context,
                                                                        np.full(9, 1e-3))
        step = controller.step(context)
        assert step.planned_px > 0.0
        controller.set_state(context, step)
        assert controller.get_expects_change_output_port().Eval(context)[0] == expected


@pytest.mark.parametrize("module, argv", [
    ("diagrams.simulate", ["--scenario", "cable"]),
    ("benchmarks.target_sweep", ["--scenario", "box"]),
    ("benchmarks.reproduce", []),
    ("benchmarks.vision_accuracy", ["--objects", "box"]),
    ("benchmarks.sponge_mesh", []),
    ("benchmarks.servo_step", []),
])
def test_check_validates_and_simulates_nothing(tmp_path, module, argv, capsys):
    """--check on every script: exit 0, a report, no output written (an existing result
    untouched)."""
    import importlib

    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text("old")
    extra = {"diagrams.simulate": ["--output", str(out)],
             "benchmarks.reproduce": ["--output", str(out)]}.get(module, [])
    assert importlib.import_module(module).main([*argv, *extra, "--check"]) == 0
    assert capsys.readouterr().out.strip()
    assert (out / "result.json").read_text() == "old"
    assert sorted(path.name for path in out.iterdir()) == ["result.json"]


def test_ctrl_c_while_the_script_loads_exits_130_quietly():
    """A Ctrl-C before the heavy imports are done (here: at once) ends without a
    traceback, exit 130."""
    import signal
    import time

    process = subprocess.Popen([sys.executable, "-m", "diagrams.simulate", "--help"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(0.3)  # inside the pydrake imports (they take a second or more)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode in (130, 0), stderr  # 0: it was already done
    assert b"Traceback" not in stderr


def test_a_second_run_on_one_output_folder_refuses_and_no_lock_file_is_left(tmp_path):
    from diagrams.outputs import RunOutputs

    with RunOutputs(tmp_path):
        with pytest.raises(ValueError, match="another run is writing there"):
            RunOutputs(tmp_path).__enter__()
    with RunOutputs(tmp_path):  # released at the end of the first
        pass
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_second_signal_while_the_partial_result_is_written_loses_nothing(tmp_path):
    """SIGTERM twice, 50 ms apart: the first ends the run, the second (while the result
    so far is summarised and written) is the same request: the partial result is written
    and the one line says so, never "nothing written"."""
    import signal
    import time

    out, frames = tmp_path / "out", tmp_path / "frames"
    out.mkdir()
    frames.mkdir()
    process = start_long_run(out, frames)
    process.send_signal(signal.SIGTERM)
    time.sleep(0.05)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    stderr = stderr.decode()
    assert process.returncode == 128 + signal.SIGTERM, stderr
    last = stderr.strip().splitlines()[-1]
    assert "partial result in" in last and "nothing written" not in stderr, stderr
    assert json.loads((out / "result.json").read_text())["status"] == "interrupted"


def test_sigterm_while_the_script_loads_says_so_in_one_line():
    """A SIGTERM before the heavy imports are done: one line, exit 143, no traceback."""
    import signal
    import time

    process = subprocess.Popen([sys.executable, "-m", "diagrams.simulate", "--help"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(0.3)  # inside the pydrake imports
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    if process.returncode == 0:  # it was already done
        return
    assert process.returncode == 128 + signal.SIGTERM and b"Traceback" not in stderr
    assert stderr.decode().strip() == ("python -m diagrams.simulate: interrupted (SIGTERM) "
                                       "while loading; nothing written")


def test_check_creates_no_output_folder(tmp_path, capsys):
    from diagrams.simulate import main

    assert main(["--scenario", "box", "--output", str(tmp_path / "a" / "b"), "--record",
                 str(tmp_path / "c" / "replay.html"), "--debug-frames", str(tmp_path / "d"),
                 "--check"]) == 0
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "file").write_text("")
    code, stderr = simulate(capsys, "--output", str(tmp_path / "file" / "x"), "--check")
    assert code == 2 and "cannot write there" in stderr


def test_a_run_interrupted_after_it_converged_says_both(box, monkeypatch):
    """Interrupted during the iterations after convergence: ``status`` says how the run
    ended (interrupted), ``converged`` that the servo had converged (on the frames held
    so far): docs/user-guide.md "Outputs"."""
    import diagrams.run as run_module

    def interrupt_once_converged(loop, root, iteration, directory):
        del iteration, directory
        controller = loop.controller
        context = controller.GetMyContextFromRoot(root)
        terminated = controller.termination_frame(context)
        if terminated is not None and controller.frame(context) > terminated + 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "_debug_frame", interrupt_once_converged)
    with pytest.raises(RunInterrupted) as stop:
        run(box, seed=0, target_offset=(0.05, 0.03, 0.2), debug_frames="unused",
            debug_every=1)
    result = stop.value.result
    assert result["status"] == "interrupted" and result["converged"] is True
    assert result["termination_iteration"] is not None and result["final_ase"] < 1.0
