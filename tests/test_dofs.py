"""servo.dofs: the DoFs the servo commands; the others hold, and the estimate leaves them
out (a direction the contour cannot see must neither make it singular nor drift)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from diagrams.overrides import Override
from diagrams.run import build_closed_loop, run
from diagrams.scenario import load_scenario
from diagrams.simulate import main
from diagrams.station import record_contour_at
from systems.servo_config import ServoConfig


@pytest.mark.parametrize("scenario, dofs, message", [
    ("plate_6dof", "[x, q]", "unknown ['q']"),
    ("plate_6dof", "[x, x]", "repeated ['x']"),
    ("plate_6dof", "[]", "empty"),
    ("box", "[x, z]", "among ['x', 'y', 'rz'] (the planar servo's)"),
])
def test_a_bad_dof_list_is_a_one_line_error(tmp_path, capsys, scenario, dofs, message):
    with pytest.raises(SystemExit) as stop:
        main(["--scenario", scenario, "--set", f"servo.dofs={dofs}", "--output",
              str(tmp_path / "out"), "--quiet"])
    assert stop.value.code == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "servo.dofs" in error and message in error, error


@pytest.mark.slow  # two closed loops: the default suite keeps its minute
def test_all_dofs_listed_is_the_default_servo_exactly():
    box = load_scenario("box")
    box.max_iterations = 25
    listed = load_scenario("box", [Override.set("servo.dofs=[rz, x, y]")])
    listed.max_iterations = 25
    a, b = (run(s, seed=3, target_offset=(0.03, 0.02, 0.2)) for s in (box, listed))
    assert a["ase"] == b["ase"] and a["pose_command"] == b["pose_command"]
    assert a["dofs"] == b["dofs"] == ["x", "y", "rz"]
    assert ServoConfig(motion_dimension=6, dofs=["rz", "x"]).commanded_dofs == ["x", "rz"]


@pytest.mark.slow  # a closed loop: the default suite keeps its minute
def test_a_servo_of_the_translations_holds_the_orientation_and_estimates_no_rotation():
    """plate_6dof with servo.dofs [x, y, z] on a target that only translates: converged,
    its orientation commands are the initial one at every iteration (bit for bit: nothing
    drifts), and the estimated inverse matrix has zero rows for rx, ry, rz."""
    scenario = load_scenario("plate_6dof", [Override.set("servo.dofs=[x, y, z]")])
    offset = np.array([0.03, -0.02, 0.03, 0.0, 0.0, 0.0])
    result = run(scenario, seed=0, target_offset=offset)
    assert result["status"] == "converged" and result["dofs"] == ["x", "y", "z"]
    orientations = np.array(result["pose_command"])[:, 3:]
    assert np.all(orientations == orientations[0])
    assert np.linalg.norm(result["final_pose_error"][:3]) < 1e-3
    target = record_contour_at(scenario, scenario.target_pose(offset))
    loop = build_closed_loop(scenario, target, seed=0)
    simulator = Simulator(loop.diagram, loop.create_context())
    simulator.AdvanceTo(12.5 * scenario.servo.period)
    estimator = loop.servo.GetSubsystemByName("interaction_matrix_estimator")
    context = estimator.GetMyContextFromRoot(simulator.get_context())
    inverse = estimator.get_interaction_matrix_inverse_output_port().Eval(context).reshape(
        6, -1, order="F")
    assert np.all(inverse[3:] == 0.0) and np.linalg.norm(inverse[:3]) > 0


def test_the_cable_in_space_commands_the_dofs_the_committed_measurement_picks():
    """docs/results/results.json's cable_dofs: for the stiff cable (cable_3d's torsion) five
    DoFs and six tie by the shape error (measured +0.05, standard error 0.44), so cable_3d
    keeps all six; for a torsion-free one five are decidedly better (+0.86, 0.25), the
    docs' advice. The rule on made-up rows: five lower only beyond the 10 % margin."""
    import json
    from pathlib import Path

    from benchmarks.experiments.dofs import CABLE_DOF_SETS, TORSIONS, cable_dofs_verdicts
    from diagrams.scenario import load_scenario

    numbers = json.loads((Path(__file__).parents[1] / "docs" / "results" /
                          "results.json").read_text())["cable_dofs"]
    verdicts = cable_dofs_verdicts(numbers)
    stiff, free = (verdicts[torsion] for torsion in TORSIONS)
    scenario = load_scenario("cable_3d")
    default = "[" + ", ".join(scenario.servo.commanded_dofs) + "]"
    assert CABLE_DOF_SETS[stiff["pick"]] == default
    assert free["pick"] == "five, no roll"

    def row(error):
        return {"converged": True, "final_shape_error_mm": {"max": error}}

    def cells(six, five):
        return {"cells": {f"t/{dofs}": {"torsion": "t", "rows": [row(e) for e in errors]}
                          for dofs, errors in (("all six", six), ("five, no roll", five))}}

    assert cable_dofs_verdicts(cells([2.0, 3.0], [1.0, 1.5]))["t"]["pick"] == "five, no roll"
    assert cable_dofs_verdicts(cells([2.0, 3.0], [1.95, 2.9]))["t"]["pick"] == "all six"
