import json

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from diagrams.run import build_closed_loop, run
from diagrams.scenario import Scenario, load_scenario
from diagrams.simulate import main
from diagrams.station import OpenLoop, make_station, record_contour_at
from systems.servo_controller import ServoStatus


@pytest.fixture
def box():
    return load_scenario("box")


def test_box_station_contour_is_in_the_image_and_follows_the_robot(box):
    loop = OpenLoop(make_station(box))
    contour = loop.read("contour").reshape(-1, 2)
    assert loop.read("contour_status")[0] == 0  # ExtractionStatus.OK
    np.testing.assert_allclose(loop.read("gripper_pose"), box.initial_pose_array(), atol=1e-9)
    assert np.all((contour >= 0) & (contour < [640, 480]))
    moved = record_contour_at(box, box.initial_pose_array() + [0.05, 0.0, 0.0]).reshape(-1, 2)
    # 5 cm along world x is ~ fx * 0.05 / depth pixels to the right, same rows.
    shift = moved - contour
    assert shift[:, 0] == pytest.approx(np.full(50, shift[0, 0]), abs=0.05)
    depth = box.camera.position[2] - (0.002 + box.object.thickness)  # to the top face
    assert shift[0, 0] == pytest.approx(554.256 * 0.05 / depth, rel=0.01)
    np.testing.assert_allclose(shift[:, 1], 0.0, atol=0.05)


def test_closed_loop_box_converges_with_paper_defaults(box):
    result = run(box, seed=0, target_offset=(0.05, 0.03, 0.2))
    assert result["converged"] and result["status"] == "converged"
    assert result["final_ase"] < 1.0
    assert result["ase"][0] > 2.0  # started far from the target
    assert np.linalg.norm(result["final_pose_error"][:2]) < 0.01
    assert abs(result["final_pose_error"][2]) < 0.03
    # After termination the pose is held: the recorded tail is flat.
    tail = result["ase"][result["iterations"]:]
    assert len(tail) == box.post_termination_iterations
    assert np.ptp(tail) < 1e-3


def test_runs_are_deterministic_and_contexts_independent(box):
    box.max_iterations = 30
    a = run(box, seed=1, target_offset=(0.02, 0.0, 0.1))
    b = run(box, seed=1, target_offset=(0.02, 0.0, 0.1))
    assert a["ase"] == b["ase"]
    c = run(box, seed=2, target_offset=(0.02, 0.0, 0.1))
    assert c["ase"][1:] != a["ase"][1:]  # another seed, other initial motions

    target = record_contour_at(box, [0.02, 0.0, 0.1])
    loop = build_closed_loop(box, target, seed=1)
    simulator = Simulator(loop.diagram, loop.create_context())
    simulator.AdvanceTo(10.5 * box.servo.period)
    snapshot = simulator.get_context().Clone()
    simulator.AdvanceTo(20.5 * box.servo.period)
    later = loop.diagram.GetOutputPort("ase").Eval(simulator.get_context())[0]
    replay = Simulator(loop.diagram, snapshot)
    replay.AdvanceTo(20.5 * box.servo.period)
    assert loop.diagram.GetOutputPort("ase").Eval(replay.get_context())[0] == later
    assert loop.diagram.GetOutputPort("status").Eval(snapshot)[0] == ServoStatus.SERVOING
    # The run's bookkeeping is in the Context too: a reset context starts over.
    controller = loop.controller
    assert controller.frame(controller.GetMyContextFromRoot(simulator.get_context())) == 21
    fresh = loop.create_context()
    assert controller.frame(controller.GetMyContextFromRoot(fresh)) == 0


def test_scenario_validation_messages():
    bad = Scenario()
    bad.servo.window_size = 0
    with pytest.raises(ValueError, match="window_size"):
        bad.validate()
    worse = Scenario(method="hexapod")
    with pytest.raises(ValueError, match="method must be one of"):
        worse.validate()
    with pytest.raises(ValueError, match="robot must be one of"):
        load_scenario("box", robot="hexapod")
    with pytest.raises(FileNotFoundError, match="built-in scenarios"):
        load_scenario("no_such_scenario")
    floating = load_scenario("box")
    floating.object.grasp_point = [0.0, 0.2]  # beside the plate: no handle can reach it
    with pytest.raises(ValueError, match="not beyond one of its ends"):
        floating.validate()


def test_a_grasp_beyond_the_plate_is_a_handle_outside_the_contour():
    scenario = load_scenario("box_arm")
    (centre, size) = scenario.object.handle()
    np.testing.assert_allclose(centre, [-0.19, 0.0])
    np.testing.assert_allclose(size, [0.08, scenario.object.handle_width])
    assert load_scenario("box").object.handle() is None


def test_script_writes_result_contract(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["--scenario", "box", "--seed", "0", "--target-offset", "0.02", "0", "0.05",
                 "--max-iterations", "25", "--step-policy", "constant", "--output", str(out),
                 "--quiet"]) == 0
    result = json.loads((out / "result.json").read_text())
    for key in ("scenario", "method", "seed", "iterations", "ase", "final_ase", "converged",
                "status", "target_offset", "wall_time_s", "params"):
        assert key in result
    assert result["scenario"] == "box" and result["method"] == "pca-inverse"
    assert len(result["ase"]) == result["iterations"] == 25
    assert result["status"] == "max_iterations" and not result["converged"]
    assert result["target_offset"] == [0.02, 0.0, 0.05]
    assert result["params"]["servo"]["gain"] == 0.01
    assert result["overrides"] == ["--max-iterations 25", "--step-policy constant",
                                   "--target-offset 0.02 0.0 0.05"]
    assert (out / "ase.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv, message", [
    (["--scenario", "nope"], "no scenario"),
    (["--target-offset", "1", "2"], "target_offset needs 3 values"),
    (["--scenario", "plate_6dof", "--target-offset", "0.01", "0", "0.1"],
     "target_offset of a spatial servo needs 6 values"),
    (["--scenario", "box", "--target-offset", "0.01", "0", "0", "0", "0", "0.1"],
     "target_offset needs 3 values"),
    (["--scenario", "plate_6dof", "--robot", "gantry"], "needs robot: !Arm"),
    (["--scenario", "plate_6dof", "--method", "moments"], "image-moments baseline is planar"),
    (["--scenario", "plate_6dof", "--set", "initial_pose=[0, 0, 0.1, 0, 0.9, 0]"],
     "into the table"),
    (["--scenario", "cable", "--contour", "rgbd"], "needs a rigid plate"),
    (["--target-offset", "nan", "0", "0"], "finite"),
    (["--method", "magic"], "invalid choice"),
    (["--max-iterations", "2"], "max_iterations"),
    (["--target-contour", "/no/such/target.json"], "--target-contour"),
    (["--scenario", "box", "--tracking", "marker"], "!Rendered has it"),
    (["--scenario", "box_arm_lcm", "--set", "lcm_buses=[1]"], "wrong shape for its field"),
    (["--scenario", "box", "--scenario-text", "lcm_buses: 5"], "wrong shape for its field"),
    (["--scenario", "box", "--set", "max_iterations=50\nmax_iterations: 7"],
     "must be one line"),
    (["--scenario", "box", "--set", "name=" + "a" * 120_000], "more than a scenario holds"),
    (["--scenario", "box", "--set", "name=" + "a" * 1000], "1 to 100 characters"),
    (["--scenario", "box", "--scenario-text", "servo: {gain: " + "1" * 70_000 + "}"],
     "more than a scenario holds"),
])
def test_script_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, message):
    """One line and exit 2, at once (sizes are bounded before anything is parsed)."""
    import time

    start = time.perf_counter()
    with pytest.raises(SystemExit) as exit_info:
        main(argv + ["--output", str(tmp_path)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and len(err) < 1000
    assert time.perf_counter() - start < 5.0


def test_a_scenario_file_too_large_is_refused_unread(tmp_path, capsys):
    """A 50 MB number in a scenario file took PyYAML 356 s to refuse: now the file's size
    is refused before it is read."""
    import time

    path = tmp_path / "huge.yaml"
    path.write_text("base: box\nservo: {gain: " + "1" * (1 << 20) + "}\n")
    start = time.perf_counter()
    with pytest.raises(SystemExit) as exit_info:
        main(["--scenario", str(path), "--output", str(tmp_path / "out"), "--check"])
    assert exit_info.value.code == 2 and time.perf_counter() - start < 2.0
    assert "more than a scenario holds" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("name, offset", [("box", (0.05, 0.03, 0.2)),
                                          ("cable", (-0.04, -0.03, 0.5))])
def test_lwr_closed_loop_converges(name, offset):
    result = run(load_scenario(name, robot="lwr"), seed=0, target_offset=offset)
    assert result["converged"] and result["final_ase"] < 1.0
    assert result["robot"] == "arm"
    assert result["tracking_error"]["servoing"]["xy_mm_median"] < 2.0
    assert result["workspace_limited_iterations"] == 0


def test_meshcat_recording_shows_the_scene_and_both_contours(tmp_path):
    from pydrake.geometry import Meshcat, MeshcatParams

    scenario = load_scenario("cable")
    scenario.max_iterations = 12
    meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    result = run(scenario, seed=0, target_offset=(-0.08, 0.04, 0.5), meshcat=meshcat,
                 record=tmp_path / "replay.html")
    html = (tmp_path / "replay.html").read_text()
    assert len(html) > 100_000
    for path in ("contours/target", "contours/current/0", "camera/axis_2",
                 "illustration/cable/cable_segment_0", "illustration/arm/link_3",
                 "illustration/table_visual"):
        assert meshcat.HasPath(f"/drake/{path}"), path
    assert len(result["ase"]) == 12


@pytest.mark.slow
def test_non_symmetric_l_shape_converges():
    result = run(load_scenario("l_shape"), seed=0, target_offset=(0.04, -0.03, 0.25))
    assert result["converged"] and result["final_ase"] < 1.0
    assert np.linalg.norm(result["final_pose_error"][:2]) < 0.01


def test_contour_noise_is_seeded_white_and_of_the_requested_size(box):
    box.contour_noise_px = 0.5
    target = record_contour_at(box, [0.02, 0.0, 0.1])
    differences = []
    for _ in range(2):
        loop = build_closed_loop(box, target, seed=3)
        simulator = Simulator(loop.diagram, loop.create_context())
        samples = []
        for i in range(40):
            simulator.AdvanceTo((i + 0.5) * box.servo.period)
            root = simulator.get_context()
            samples.append(loop.diagram.GetOutputPort("contour").Eval(root)
                           - loop.diagram.GetOutputPort("true_contour").Eval(root))
        differences.append(np.array(samples))
    np.testing.assert_array_equal(differences[0], differences[1])  # same seed, same noise
    noise = differences[0][1:]
    assert np.std(noise) == pytest.approx(0.5, rel=0.05)
    assert abs(np.corrcoef(noise[:-1].ravel(), noise[1:].ravel())[0, 1]) < 0.05


def test_a_noisy_target_is_the_seed_s_whatever_ran_before(box):
    """The target is recorded through the noisy sensor: its noise depends on the seed
    only (Drake's default seeds count the random sources built so far in the process),
    and is not the loop's stream (which would cancel the noise at one frame)."""
    from diagrams.run import target_noise_seed

    box.contour_noise_px = 0.5
    first = record_contour_at(box, [0.02, 0.0, 0.1], seed=4)
    make_station(box)  # more random sources in the process
    np.testing.assert_array_equal(record_contour_at(box, [0.02, 0.0, 0.1], seed=4), first)
    other = record_contour_at(box, [0.02, 0.0, 0.1], seed=5)
    assert 0.3 < np.std(other - first) < 1.0  # two draws of sigma 0.5: 0.71
    assert target_noise_seed(4) not in (4, target_noise_seed(5))


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_rendered_camera_closed_loop_converges_with_a_tilted_rolled_camera():
    scenario = load_scenario("box_tilted")
    assert scenario.sensor.kind == "rendered" and scenario.servo.gain == 0.1
    result = run(scenario, seed=0, target_offset=(0.05, 0.03, 0.2))
    assert result["converged"] and result["final_ase"] < 1.0
    assert result["sensor"] == "rendered"
    assert np.linalg.norm(result["final_pose_error"][:2]) < 0.015


@pytest.mark.slow
def test_rendered_cable_closed_loop_converges_with_the_gantry():
    """The rendered cable on the gantry, the README's target, two seeds: a run is
    converged only with every sample within the rendered camera's 4 px and the cable
    within 5 mm of its target shape; at least one is (measured: seed 1 converged at
    1.9 px, 3.4 mm; seed 0 stalled with its tip 7.2 px off, 12.9 mm: a wrong end the ASE,
    0.15 px, alone would have called converged)."""
    outcomes = []
    for seed in (0, 1):
        scenario = load_scenario("cable", robot="gantry", sensor="rendered")
        scenario.servo.gain = 0.1  # image noise: see docs/vision.md "Noise and the gain"
        result = run(scenario, seed=seed, target_offset=(-0.04, -0.03, 0.5))
        if result["converged"]:
            assert result["final_ase"] < 1.0
            assert result["final_max_sample_error_px"] <= result["max_sample_error_bound_px"]
            assert result["final_shape_error_mm"]["max"] < 5.0
        outcomes.append(result["converged"])
    assert any(outcomes)
    assert result["ase"][0] > 1.0


def test_a_target_the_camera_cannot_see_is_a_clear_error():
    scenario = load_scenario("box", sensor="rendered")
    scenario.camera.position, scenario.camera.target = [0.9, 0.0, 1.0], [0.9, 0.0, 0.0]
    with pytest.raises(ValueError, match="cannot see the object's contour"):
        record_contour_at(scenario, [0.05, 0.0, 0.0])


def test_script_sensor_gain_noise_and_debug_frames_flags(tmp_path):
    out = tmp_path / "run"
    assert main(["--scenario", "box", "--sensor", "rendered", "--gain", "0.1",
                 "--contour-noise", "0.2", "--seed", "1", "--target-offset", "0.03", "0", "0.1",
                 "--max-iterations", "12", "--output", str(out),
                 "--debug-frames", str(out / "frames"), "--quiet"]) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["sensor"] == "rendered"
    assert result["params"]["servo"]["gain"] == 0.1
    assert result["params"]["contour_noise_px"] == 0.2
    assert result["holding_iterations"] == 0
    frames = sorted((out / "frames").glob("frame_*.png"))
    assert [f.name for f in frames] == ["frame_00000.png", "frame_00010.png"]


@pytest.mark.parametrize("name, extra", [("box", set()), ("cable", set()),
                                         ("box_marker", {"color_image", "marker_status"})])
def test_the_station_has_the_same_ports_for_every_kind(name, extra):
    station = make_station(load_scenario(name)).diagram
    assert [station.get_input_port(i).get_name()
            for i in range(station.num_input_ports())] == ["pose_command"]
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert outputs == {"gripper_pose", "contour", "contour_status", "true_contour",
                       "object_points"} | extra
    assert station.GetOutputPort("contour").size() == 100


def test_scenarios_are_tagged_kinds_and_overlays_of_a_base():
    from diagrams.cable import Cable
    from diagrams.kuka_arm import Arm
    from diagrams.objects import Box
    from diagrams.sensors import Rendered

    marker = load_scenario("box_marker")  # box -> box_arm -> box_marker
    assert isinstance(marker.robot, Arm) and isinstance(marker.object, Box)
    assert isinstance(marker.sensor, Rendered) and marker.sensor.tracking == "marker"
    assert marker.robot.tool_reach == -0.12 and marker.robot.base_position[0] == -0.67
    assert marker.object.grasp_point == [-0.23, 0.0]  # from box_arm
    assert marker.object.length == 0.30 and marker.servo.gain == 0.1  # from box, box_arm
    assert marker.base == "box_arm" and marker.plant.time_step == 1e-3
    assert isinstance(load_scenario("cable_tilted").object, Cable)


def test_a_yaml_method_is_honoured_and_old_files_name_the_new_form(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("base: box\nmethod: pca-direct\nservo: {broyden_gain: 0.25}\n")
    mine = load_scenario(str(path))
    assert mine.method == "pca-direct" and mine.name == "mine"
    assert mine.servo.broyden_gain == 0.25 and mine.object.kind == "box"
    assert load_scenario(str(path), method="pca-broyden").method == "pca-broyden"
    old = tmp_path / "old.yaml"
    old.write_text("name: old\nrobot: lwr\nobject_kind: cable\nservo: {estimate: direct}\n")
    with pytest.raises(ValueError, match="old form.*object: !Box | !LPlate | !Cable"):
        load_scenario(str(old))
    old.write_text("name: old\nservo: {estimate: direct}\n")
    with pytest.raises(ValueError, match="set by the method now"):
        load_scenario(str(old))
    old.write_text("name: old\nrobot: !Hexapod {}\n")
    with pytest.raises(ValueError, match="Hexapod"):
        load_scenario(str(old))


@pytest.mark.slow  # the default suite keeps its minute
def test_script_runs_the_broyden_method_and_a_scenario_method(tmp_path):
    out = tmp_path / "broyden"
    assert main(["--scenario", "box", "--method", "pca-broyden", "--seed", "0",
                 "--target-offset", "0.02", "0", "0.05", "--max-iterations", "15",
                 "--output", str(out), "--quiet"]) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["method"] == "pca-broyden" and result["params"]["method"] == "pca-broyden"
    path = tmp_path / "direct.yaml"
    path.write_text("base: box\nmethod: pca-direct\n")
    assert main(["--scenario", str(path), "--seed", "0", "--target-offset", "0.02", "0", "0.05",
                 "--max-iterations", "8", "--output", str(tmp_path / "d"), "--quiet"]) == 0
    assert json.loads((tmp_path / "d" / "result.json").read_text())["method"] == "pca-direct"


def test_the_servo_decides_the_stall_in_its_context_and_the_monitor_ends_the_run(box):
    """An unreachable target (the contour of a box twice as large: no rigid motion
    matches it) cannot be met: the best ASE stops improving, the controller says
    STALLED, and the run ends exactly stall_iterations after the best iteration."""
    larger = load_scenario("box")
    larger.object.length, larger.object.width = 0.6, 0.2
    target = record_contour_at(larger, larger.initial_pose_array())
    # The paper's loop (the robust one also ends a servo at rest: the next test).
    box.servo.stall_iterations, box.servo.recoveries = 25, 0
    box.servo.termination = "paper"
    result = run(box, seed=0, target_offset=(0.0, 0.0, 0.0), target_contour=target)
    assert result["status"] == "stalled" and not result["converged"]
    assert result["termination_iteration"] is None
    best_ase, best = np.inf, 0  # the rule, replayed on the logged ASE
    for i, ase in enumerate(result["ase"]):
        if ase < best_ase * (1.0 - box.servo.stall_tolerance):
            best_ase, best = ase, i
    assert len(result["ase"]) - 1 == max(best, box.servo.window_size) + 25
    assert min(result["ase"]) > 1.0


def test_a_stall_is_met_by_fresh_random_motions_before_the_run_is_stalled(box):
    """Recovery (beyond the paper): each time the servo is stuck above the threshold (at
    rest: its motion vanished, or the stall detector fired), M random motions rebuild the
    window (status RECOVERING), up to ``recoveries`` times; then STALLED."""
    larger = load_scenario("box")
    larger.object.length, larger.object.width = 0.6, 0.2
    target = record_contour_at(larger, larger.initial_pose_array())
    box.servo.stall_iterations, box.servo.recoveries = 25, 2
    result = run(box, seed=0, target_offset=(0.0, 0.0, 0.0), target_contour=target)
    M = box.servo.window_size
    assert result["status"] == "stalled" and result["recoveries"] == 2
    assert result["recovering_iterations"] == 2 * M
    phases = "".join("r" if phase == "recovering" else "." for phase in result["servo_status"])
    assert [len(burst) for burst in phases.split(".") if burst] == [M, M]
    assert result["servo_status"][-1] == "stalled" and min(result["ase"]) > 1.0


@pytest.mark.parametrize("name, function", [
    pytest.param("cable", "extract_open_contour", marks=pytest.mark.slow),
    ("box", "extract_closed_contour")])
def test_each_frame_is_rendered_and_extracted_once_a_settling_target_once(name, function,
                                                                        monkeypatch):
    """One extraction per servo iteration (the ROI update's result is the frame's, not
    extracted again by the stages sampling after it), one for the target (nothing is
    rendered or extracted while it settles)."""
    import systems.contour_extractor as extractor

    calls = []
    original = getattr(extractor, function)
    monkeypatch.setattr(extractor, function, lambda *a, **k: calls.append(1) or original(*a, **k))
    renders = count_renders(monkeypatch)
    scenario = load_scenario(name, robot="gantry", sensor="rendered")
    scenario.max_iterations = 12
    record_contour_at(scenario, scenario.initial_pose_array() + [0.02, 0.0, 0.05])
    assert len(calls) == 1 and len(renders) == 1
    result = run(scenario, seed=0, target_offset=(0.02, 0.0, 0.05))
    # Two targets recorded (one look each), then one render and one extraction per frame.
    assert len(calls) == len(renders) == 1 + 1 + len(result["ase"])


def count_renders(monkeypatch) -> list:
    """Every new colour image of the stations built from now on (a pass-through behind
    the RgbdSensor, recomputed exactly when the sensor's image is)."""
    from pydrake.common.value import AbstractValue
    from pydrake.systems.framework import LeafSystem
    from pydrake.systems.sensors import ImageRgba8U

    import diagrams.sensors as sensors

    renders, original = [], sensors.add_rendered_camera

    class Counted(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareAbstractInputPort("image", AbstractValue.Make(ImageRgba8U()))
            self.DeclareAbstractOutputPort("image", lambda: AbstractValue.Make(ImageRgba8U()),
                                           self._copy, {self.all_input_ports_ticket()})

        def _copy(self, context, value):
            renders.append(1)
            value.set_value(self.get_input_port().Eval(context))

    class Shim:
        def __init__(self, port):
            self.port = port

        def color_image_output_port(self):
            return self.port

    def counted(builder, *args, **kwargs):
        counter = builder.AddSystem(Counted())
        builder.Connect(original(builder, *args, **kwargs).color_image_output_port(),
                        counter.get_input_port())
        return Shim(counter.get_output_port())

    monkeypatch.setattr(sensors, "add_rendered_camera", counted)
    return renders


def test_the_script_takes_the_step_policy_and_termination_and_records_them(tmp_path):
    assert main(["--scenario", "box", "--seed", "0", "--target-offset", "0.02", "0", "0.05",
                 "--step-policy", "adaptive", "--termination", "paper", "--output",
                 str(tmp_path), "--quiet"]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["params"]["servo"]["step_policy"] == "adaptive"
    assert result["termination"] == "paper" and result["status"] == "converged"
    assert result["iterations"] < 60  # the paper's constant alpha needs hundreds here


def test_the_readme_run_ends_with_its_contour_on_its_target(tmp_path, capsys):
    """The README's first command, as written (its output folder moved here; the replay
    too, in the slow set): converged, every sample of the final contour (result.json's,
    recomputed) within the sensor's bound of the target's, and the summary line says so
    with significant digits."""
    import re
    import shlex

    from benchmarks.tables import ROOT
    from systems.contour_window import sample_errors

    readme = (ROOT / "README.md").read_text()
    command = next(line for line in readme.splitlines() if "diagrams.simulate" in line)
    argv = shlex.split(command.split("-m diagrams.simulate", 1)[1])
    argv[argv.index("--output") + 1] = str(tmp_path / "cable")
    record = argv.index("--record")
    del argv[record:record + 2]  # the replay costs a second; test_meshcat_recording's
    assert main([*argv, "--quiet"]) == 0
    result = json.loads((tmp_path / "cable" / "result.json").read_text())
    assert result["status"] == "converged" and result["scenario"] == "cable"
    final, target = (np.array(result[key]) for key in ("final_contour", "target_contour"))
    errors = sample_errors(final, target, result["params"]["servo"]["num_samples"])
    assert errors.max() == pytest.approx(result["final_max_sample_error_px"])
    assert errors.max() <= result["max_sample_error_bound_px"] == 2.0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert re.search(r"converged after \d+ iterations, final ASE [0-9.e-]+ px \(largest "
                     r"sample [0-9.e-]+ px, RMS [0-9.e-]+ px, shape [0-9.e-]+ mm max\)",
                     line), line
    # The cable itself is where it was when the target was recorded: every node within
    # 2 mm (0.43 mm measured; a curled tip was 10 px and tens of mm off).
    assert result["final_shape_error_mm"]["max"] < 2.0


def test_the_summary_line_shows_small_errors_in_significant_digits():
    from diagrams.results import summary_line

    result = {"scenario": "box", "method": "pca-inverse", "seed": 0, "status": "converged",
              "iterations": 31, "final_ase": 2.3e-5, "final_max_sample_error_px": 7.6e-4,
              "final_rms_sample_error_px": 4.8e-4, "wall_time_s": 1.2}
    line = summary_line(result, "out")
    assert "final ASE 2.3e-05 px (largest sample 0.00076 px, RMS 0.00048 px)" in line
    assert "0.000 px" not in line
    assert "final ASE none" in summary_line(dict(result, final_ase=None), "out")
    shaped = summary_line(dict(result, final_shape_error_mm={"max": 0.4276, "rms": 0.2}), "out")
    assert "RMS 0.00048 px, shape 0.428 mm max)" in shaped


def test_a_closed_contour_is_drawn_closed_and_an_open_one_open():
    """The last sample joined to the first for a closed contour (the Meshcat target line,
    the notebooks' plots), not for a cable's open one."""
    from diagrams.visualization import polyline, show_target_contour

    points = np.arange(8.0).reshape(4, 2)
    closed, open_ = polyline(points, True), polyline(points, False)
    assert closed.shape == (5, 2) and np.array_equal(closed[-1], points[0])
    assert np.array_equal(open_, points)

    class Lines:
        def SetLine(self, path, vertices, width, rgba):  # noqa: N802 (Meshcat's name)
            self.vertices = np.asarray(vertices)

    camera = make_station(load_scenario("box")).camera
    contour = np.array([300.0, 200.0, 340.0, 200.0, 340.0, 260.0])
    for closed_contour, count in ((True, 4), (False, 3)):
        lines = Lines()
        show_target_contour(lines, camera, contour, 0.01, closed=closed_contour)
        assert lines.vertices.shape == (3, count)
