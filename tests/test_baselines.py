"""The paper's baselines: Fourier-coefficient and image-moments features."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.run import run
from diagrams.scenario import load_scenario
from diagrams.servo import ServoConfig, make_servo_diagram
from diagrams.simulate import main
from diagrams.station import record_contour_at
from systems.control_law import normalized_control_motion
from systems.fourier_feature import (
    FourierFeature,
    fourier_coefficients,
    fourier_parameters,
    fourier_reconstruction,
)
from systems.image_moments import (
    ImageMomentsFeature,
    moment_features,
    moments_interaction_matrix,
    nearest_orientation,
    polygon_moments,
)
from tests.conftest import LinearContourPlant, advance_periodic

K = 50


@pytest.mark.parametrize("closed", [True, False])
def test_fourier_fit_reconstructs_a_first_order_curve(closed):
    rho = fourier_parameters(K, closed)
    u = 320.0 + 80.0 * np.cos(rho) - 30.0 * np.sin(rho)
    v = 240.0 - 20.0 * np.cos(rho) + 60.0 * np.sin(rho)
    contour = np.column_stack([u, v]).ravel()
    s = fourier_coefficients(contour, closed)
    np.testing.assert_allclose(s, [320, 80, -30, 240, -20, 60], atol=1e-9)
    np.testing.assert_allclose(fourier_reconstruction(s, K, closed), contour, atol=1e-9)


def test_fourier_parameterisations_of_closed_and_open_contours():
    closed, open_ = fourier_parameters(K, True), fourier_parameters(K, False)
    assert closed[0] == 0 and closed[-1] < 2 * np.pi  # one period, the loop not repeated
    assert open_[0] == 0 and open_[-1] == pytest.approx(np.pi)  # half a period, end to end
    # A higher order fits a higher harmonic that order 1 cannot.
    rho = fourier_parameters(K, True)
    contour = np.column_stack([100 + 10 * np.cos(2 * rho), 50 + 5 * np.sin(2 * rho)]).ravel()
    assert np.abs(fourier_reconstruction(fourier_coefficients(contour, True, 2), K, True, 2)
                  - contour).max() < 1e-9
    assert np.abs(fourier_reconstruction(fourier_coefficients(contour, True, 1), K, True, 1)
                  - contour).max() > 4.0
    with pytest.raises(ValueError, match="order"):
        fourier_coefficients(contour[:4], True, 2)


def test_fourier_feature_system_fix_value_eval():
    system = FourierFeature(ServoConfig(num_samples=K, window_size=3), closed=False)
    context = system.CreateDefaultContext()
    rho = fourier_parameters(K, False)
    contours = [np.column_stack([300 + j + 50 * np.cos(rho), 200 + 40 * np.sin(rho)]).ravel()
                for j in range(5)]
    system.get_target_contour_input_port().FixValue(context, contours[0])
    np.testing.assert_allclose(system.get_target_feature_output_port().Eval(context),
                               [300, 50, 0, 200, 0, 40], atol=1e-9)
    for contour in contours:
        system.get_contour_input_port().FixValue(context, contour)
        advance_periodic(system, context)
    window = system.get_feature_window_output_port().Eval(context).reshape(6, 4, order="F")
    np.testing.assert_allclose(window[0], [301, 302, 303, 304], atol=1e-9)  # a_0 of u
    np.testing.assert_allclose(system.get_feature_output_port().Eval(context), window[:, -1])
    system.get_contour_input_port().FixValue(context, np.full(2 * K, np.nan))  # lost frame
    advance_periodic(system, context)
    assert system.get_contour_valid_output_port().Eval(context)[0] == 0
    np.testing.assert_allclose(system.get_feature_window_output_port().Eval(context),
                               window.ravel(order="F"))


def rectangle(length, width, angle, centre, n=K):
    t = np.linspace(0, 1, n, endpoint=False)
    # Walk the rectangle's perimeter uniformly.
    perimeter = 2 * (length + width)
    d = t * perimeter
    pts = np.empty((n, 2))
    for i, di in enumerate(d):
        if di < length:
            pts[i] = [di - length / 2, -width / 2]
        elif di < length + width:
            pts[i] = [length / 2, di - length - width / 2]
        elif di < 2 * length + width:
            pts[i] = [length / 2 - (di - length - width), width / 2]
        else:
            pts[i] = [-length / 2, width / 2 - (di - 2 * length - width)]
    c, s = np.cos(angle), np.sin(angle)
    return (pts @ np.array([[c, s], [-s, c]]) + centre).ravel()


def test_polygon_moments_of_a_rotated_rectangle():
    contour = rectangle(200.0, 50.0, 0.3, [320.0, 240.0])
    moments = polygon_moments(contour.reshape(-1, 2))
    assert moments.area == pytest.approx(200 * 50)
    np.testing.assert_allclose(moments.centroid, [320, 240], atol=1e-9)
    s = moment_features(contour)
    assert s[2] == pytest.approx(0.3)
    # Orientation either way round, and modulo pi.
    np.testing.assert_allclose(moment_features(contour.reshape(-1, 2)[::-1].ravel()), s)
    assert nearest_orientation(0.3 - np.pi, 0.25) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="no area"):
        polygon_moments(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))


@pytest.mark.parametrize("name", ["box", pytest.param("box_tilted", marks=pytest.mark.slow)])
def test_moments_analytic_matrix_matches_finite_differences_of_the_projected_sensor(name):
    """The analytic L against central differences of s(c(r)) from the exact projection:
    exact for the camera looking down at the table (plane parallel to the image), a
    first-order approximation for the tilted and rolled one."""
    scenario = load_scenario(name, sensor="projected")
    r0 = np.array([0.02, -0.01, 0.1])
    steps = np.array([1e-3, 1e-3, 1e-3])
    L_fd = np.zeros((3, 3))
    for j in range(3):
        dr = np.zeros(3)
        dr[j] = steps[j]
        plus = moment_features(record_contour_at(scenario, r0 + dr))
        minus = moment_features(record_contour_at(scenario, r0 - dr))
        L_fd[:, j] = (plus - minus) / (2 * steps[j])
    camera = scenario.camera.make_camera()
    grasp_world = np.array([*r0[:2], scenario.object.contour_height()])
    centroid = moment_features(record_contour_at(scenario, r0))[:2]
    L = moments_interaction_matrix(camera.plane_jacobian(grasp_world), centroid,
                                   camera.project(grasp_world)[0])
    tolerance = 1e-3 if name == "box" else 0.1
    np.testing.assert_allclose(L, L_fd, rtol=tolerance, atol=tolerance * np.abs(L_fd).max())


def test_image_moments_system_fix_value_eval():
    scenario = load_scenario("box")
    system = ImageMomentsFeature(scenario.servo, scenario.camera.make_camera(),
                                 scenario.object.contour_height())
    context = system.CreateDefaultContext()
    contour = rectangle(200.0, 50.0, 0.3, [320.0, 240.0])
    system.get_target_contour_input_port().FixValue(
        context, rectangle(200.0, 50.0, 0.3 - np.pi + 0.05, [300.0, 240.0]))
    system.get_pose_input_port().FixValue(context, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(system.get_interaction_matrix_output_port().Eval(context),
                                  np.zeros(9))  # no contour yet
    system.get_contour_input_port().FixValue(context, contour)
    advance_periodic(system, context)
    np.testing.assert_allclose(system.get_feature_output_port().Eval(context), [320, 240, 0.3])
    # The target's axis is taken nearest the current one (0.35, not 0.35 - pi).
    np.testing.assert_allclose(system.get_target_feature_output_port().Eval(context),
                               [300, 240, 0.35])
    L = system.get_interaction_matrix_output_port().Eval(context).reshape(3, 3, order="F")
    G = system.get_interaction_matrix_inverse_output_port().Eval(context).reshape(3, 3,
                                                                                 order="F")
    np.testing.assert_allclose(L @ G, np.eye(3), atol=1e-9)


def test_normalized_control_is_a_fixed_step_in_amplitude_units():
    scale = np.array([0.015, 0.015, np.radians(5)])
    G = np.diag([1e-3, 2e-3, 1e-2])
    motion = normalized_control_motion(G, np.array([10.0, 0.0, 0.0]), np.zeros(3), 0.2, scale)
    np.testing.assert_allclose(motion, [-0.2 * 0.015, 0, 0])
    assert np.linalg.norm(motion / scale) == pytest.approx(0.2)
    assert not np.any(normalized_control_motion(G, np.ones(3), np.ones(3), 0.2, scale))


def test_moments_refuses_a_cable_with_a_clear_message(tmp_path, capsys):
    with pytest.raises(ValueError, match="closed contour"):
        make_servo_diagram(ServoConfig(), "moments", 0.5, closed_contour=False)
    with pytest.raises(ValueError, match="calibrated camera"):
        make_servo_diagram(ServoConfig(), "moments", 0.3)
    with pytest.raises(SystemExit) as exit_info:
        main(["--scenario", "cable", "--method", "moments", "--quiet", "--output",
              str(tmp_path)])
    assert exit_info.value.code == 2
    assert "closed contour" in capsys.readouterr().err


@pytest.mark.parametrize("name, method, offset", [
    pytest.param("box", "moments", (0.05, 0.03, 0.2), marks=pytest.mark.slow),
    pytest.param("box", "fourier", (0.05, 0.03, 0.2), marks=pytest.mark.slow),
    pytest.param("cable", "fourier", (-0.04, -0.03, 0.5), marks=pytest.mark.slow),
])
def test_baselines_converge_in_the_same_scene(name, method, offset):
    """Our default loop with a baseline's feature: converged, every sample within the
    sensor's bound (the baselines' fixed normalised step takes the box some 350
    iterations to bring the last samples within 2 px)."""
    scenario = load_scenario(name, robot="gantry", method=method)
    result = run(scenario, seed=0, target_offset=offset)
    assert result["converged"] and result["final_ase"] < 1.0
    assert result["final_max_sample_error_px"] <= result["max_sample_error_bound_px"]
    assert result["method"] == method
    assert result["max_sample_error_px"][0] > 10 * result["max_sample_error_bound_px"]  # a move
    assert result["iterations"] < 500


def test_baseline_servo_subdiagram_simulates_on_its_own(linear_object):
    """The Fourier servo around the linear toy plant (no scene): ASE decreases."""
    _, A = linear_object
    rho = fourier_parameters(K, True)
    c0 = np.column_stack([320 + 100 * np.cos(rho), 240 + 60 * np.sin(rho)]).ravel()
    builder = DiagramBuilder()
    plant = builder.AddSystem(LinearContourPlant(c0, A))
    servo = builder.AddSystem(make_servo_diagram(ServoConfig(), "fourier", 3.0))
    target = builder.AddSystem(ConstantVectorSource(c0 + A @ np.array([0.5, -0.4, 0.4])))
    builder.Connect(plant.get_output_port(), servo.GetInputPort("contour"))
    builder.Connect(target.get_output_port(), servo.GetInputPort("target_contour"))
    builder.Connect(servo.GetOutputPort("pose_command"), plant.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ase = servo.GetOutputPort("ase")
    simulator.AdvanceTo(0.5)
    first = ase.Eval(servo.GetMyContextFromRoot(simulator.get_context()))[0]
    simulator.AdvanceTo(4.0)
    last = ase.Eval(servo.GetMyContextFromRoot(simulator.get_context()))[0]
    assert first > 1.0 and last < 0.5 * first
