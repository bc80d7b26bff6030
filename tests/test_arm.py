"""The KUKA arm option: offline models, planar tracking, gravity compensation."""

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from diagrams import arm_models
from diagrams.arm_models import ARMS, arm_sdf, model_path
from diagrams.kuka_arm import add_gravity_feedforward
from diagrams.run import run
from diagrams.scenario import load_scenario
from diagrams.station import OpenLoop, make_station


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_models_load_offline_and_match_their_published_geometry(arm):
    spec = ARMS[arm]
    assert model_path(arm).read_text() == arm_sdf(spec), \
        "models/*.sdf are stale: run python -m diagrams.arm_models"
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(model_path(arm)))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0"))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    assert plant.num_positions() == 7 and plant.num_actuators() == 7
    flange = plant.GetFrameByName("flange").CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(flange, [0, 0, sum(spec.joint_offsets) + spec.flange_offset])
    np.testing.assert_allclose(np.degrees(plant.GetPositionUpperLimits()),
                               spec.position_limits_deg, rtol=1e-6)
    np.testing.assert_allclose(np.degrees(plant.GetVelocityUpperLimits()),
                               spec.velocity_limits_deg, rtol=1e-6)
    assert plant.CalcTotalMass(context) == pytest.approx(sum(spec.link_masses))


def test_the_models_script_helps_and_checks_without_writing(tmp_path, monkeypatch, capsys):
    """``--help`` prints help, ``--check`` compares; neither writes a model file."""
    monkeypatch.setattr(arm_models, "MODELS_DIR", tmp_path)
    with pytest.raises(SystemExit) as stop:
        arm_models.main(["--help"])
    assert stop.value.code == 0 and "--check" in capsys.readouterr().out
    assert not list(tmp_path.iterdir())
    assert arm_models.main(["--check"]) == 1  # missing: stale, and still nothing written
    assert not list(tmp_path.iterdir())
    assert arm_models.main([]) == 0 and arm_models.main(["--check"]) == 0
    model_path("lwr4").write_text("edited by hand")
    assert arm_models.main(["--check"]) == 1
    assert "stale: " in capsys.readouterr().out
    assert model_path("lwr4").read_text() == "edited by hand"


def test_gravity_compensation_cancels_gravity_on_the_controller_model():
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(model_path("lwr4")))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0"))
    plant.Finalize()
    builder = DiagramBuilder()
    state, actuation = add_gravity_feedforward(builder, plant)
    builder.ExportInput(state, "state")
    builder.ExportOutput(actuation, "actuation")
    system = builder.Build()
    context = system.CreateDefaultContext()
    q = np.array([0.1, 1.0, -0.2, -1.5, 0.3, 0.6, 0.0])
    system.get_input_port().FixValue(context, np.concatenate([q, np.zeros(7)]))
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q)
    np.testing.assert_allclose(system.get_output_port().Eval(context),
                               -plant.CalcGravityGeneralizedForces(plant_context), atol=1e-9)
    assert abs(system.get_output_port().Eval(context)[1]) > 10.0  # shoulder load, N m


def track(station, poses, dwell):
    """Command each planar pose for ``dwell`` s; returns the measured pose at each end."""
    loop = OpenLoop(station)
    reached = []
    for pose in poses:
        loop.move_to(pose, dwell)
        reached.append(loop.read("gripper_pose"))
    return np.array(reached)


def test_lwr_tracks_a_planar_pose_sequence():
    """Servo-sized steps (2 mm, 10 mrad) every 1/30 s, i.e. a 6 cm/s ramp: reached within
    0.6 mm and 1 mrad by the next frame (measured: 0.54 mm, 0.82 mrad, the ramp lag of
    diff IK + interpolation + PD); larger moves (up to 11 cm, 0.8 rad) within 0.1 mm and
    0.1 mrad after 1 s (measured 0.05 mm; joint speeds are capped at half the limits)."""
    scenario = load_scenario("box", robot="lwr")
    station = make_station(scenario)
    r0 = scenario.initial_pose_array()
    steps = r0 + np.cumsum(np.tile([0.002, -0.002, 0.01], (10, 1)), axis=0)
    error = track(station, steps, 1.0 / 30.0) - steps
    assert np.abs(error[:, :2]).max() < 6e-4 and np.abs(error[:, 2]).max() < 1e-3
    moves = r0 + np.array([[0.05, 0.05, 0.3], [-0.1, -0.05, -0.3], [0.1, 0.15, 0.5]])
    error = track(station, moves, 1.0) - moves
    assert np.abs(error[:, :2]).max() < 1e-4 and np.abs(error[:, 2]).max() < 1e-4


def test_unreachable_pose_is_a_clear_error_not_a_crash():
    scenario = load_scenario("box", robot="lwr")
    station = make_station(scenario)
    with pytest.raises(ValueError, match="cannot reach"):
        station.robot.solve_configuration([1.5, 0.0, 0.0])
    scenario.initial_pose = [0.9, 0.0, 0.0]
    with pytest.raises(ValueError, match="outside the workspace"):
        scenario.validate()


def test_frame_pose_system_fix_value_eval():
    from pydrake.math import RigidTransform, RotationMatrix

    from systems.gripper_pose import FramePose

    X_BF = RigidTransform(RotationMatrix.MakeYRotation(np.pi), [0.0, 0.0, 0.1])
    system = FramePose(1, X_BF)
    context = system.CreateDefaultContext()
    X_WB = RigidTransform(RotationMatrix.MakeZRotation(0.3) @ RotationMatrix.MakeYRotation(np.pi),
                          [0.2, -0.1, 0.5])
    system.get_body_poses_input_port().FixValue(context, [RigidTransform(), X_WB])
    pose = system.get_pose_output_port().Eval(context)
    X_WF = X_WB.multiply(X_BF)
    np.testing.assert_allclose(pose[:2], X_WF.translation()[:2])
    assert pose[2] == pytest.approx(0.3)


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_the_measured_pose_window_removes_the_arms_pca_direct_stall():
    """The LWR tracks commands with lag, so r_{i+1} = r_i + dr_i (the paper's pose
    window) is off; on this target (50-target sweep seed 2) pca-direct stalls at ASE
    1.8 with the commanded poses and converges in 91 iterations with the measured ones."""
    scenario = load_scenario("box", robot="lwr", method="pca-direct")
    scenario.estimator_pose = "measured"
    scenario.max_iterations = 300
    result = run(scenario, 2, (0.0648, -0.0516, 0.1069))
    assert result["status"] == "converged" and result["final_ase"] < 1.0
    assert result["iterations"] < 150
    scenario.workspace.upper[2] = 4.0
    with pytest.raises(ValueError, match="yaw"):
        scenario.validate()


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_a_converged_arm_run_is_on_target_at_its_end_where_the_arm_is():
    """The arm-held cable on a larger target (the issue's seed 11, 0.8 rad): under the
    ASE alone it met the rule while the gripper lagged its command by 17-81 mm, and ended
    at 3.1 px. Now it converges only with the arm at its command (the lag bounded, in
    result.json) and every sample within the sensor's bound, and the values at the end of
    the run say so: the final ASE is the last frame's, the termination frame's beside."""
    result = run(load_scenario("cable"), 11, (0.038, -0.042, -0.822))
    assert result["status"] == "converged" and result["converged"]
    lag, bound = result["termination_lag"], result["lag_bound"]
    assert lag["position_mm"] <= bound["position_mm"] and \
        lag["rotation_mrad"] <= bound["rotation_mrad"]
    assert result["final_ase_iteration"] == len(result["ase"]) - 1 > result[
        "termination_iteration"]
    assert result["final_ase"] == result["ase"][-1] < 0.1
    assert result["final_max_sample_error_px"] <= result["max_sample_error_bound_px"] == 2.0
    assert result["termination_max_sample_error_px"] <= 2.0
    assert result["termination_ase"] == result["ase"][result["termination_iteration"]]
    assert max(result["ase"][result["termination_iteration"]:]) < 0.1  # held there
    assert np.hypot(*result["final_pose_error"][:2]) < 0.003
    assert abs(result["final_pose_error"][2]) < 0.03
