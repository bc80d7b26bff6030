import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.servo import ServoConfig, make_servo_diagram
from systems.contour_window import average_sample_error
from systems.control_law import (
    control_motion,
    excitation_motion,
    initialization_motions,
    limit_motion,
)
from systems.frame_gate import FrameVerdict
from systems.local_target import local_target
from systems.pca_feature import pca_subspace, project
from systems.servo_config import SERVO_METHODS
from systems.servo_controller import ServoController, ServoStatus
from systems.termination import termination_met
from tests.conftest import LinearContourPlant, advance_periodic

K, k, M = 50, 3, 5


def make_controller(initial_pose=(0.0, 0.0, 0.0), workspace=None, seed=0,
                    camera_resolution_px=0.5, **config):
    """A PCA servo controller for a 30 cm object (initial motions +-15 mm, +-5 deg)."""
    return ServoController(ServoConfig(num_samples=K, **config), SERVO_METHODS["pca-inverse"],
                           k, 0.3, initial_pose, workspace, seed, camera_resolution_px)


def test_ase_is_the_paper_formula():
    c = np.zeros(2 * K)
    target = np.full(2 * K, 3.0)
    assert average_sample_error(c, target) == pytest.approx(np.sqrt(2 * K) * 3.0 / (2 * K))


def test_termination_rule():
    assert termination_met(0.9, 0.95)
    assert termination_met(0.9, 0.9)
    assert not termination_met(0.9, 0.89)  # still decreasing
    assert not termination_met(1.2, 1.3)  # not below the threshold yet
    assert termination_met(0.4, 0.5, threshold=0.5)


def test_local_target_is_the_final_target_when_it_lies_in_the_subspace(linear_object):
    c0, A = linear_object
    rng = np.random.default_rng(0)
    window = c0[:, None] + A @ rng.normal(scale=0.02, size=(3, M + 1))
    subspace = pca_subspace(window)
    target = c0 + A @ np.array([0.1, -0.05, 0.3])  # reachable, far away
    result = local_target(subspace.basis, subspace.mean, window[:, -1], target, k)
    assert result.eta == 1
    assert result.psi == pytest.approx(1.0)
    np.testing.assert_allclose(result.feature, project(subspace, target, k))


def test_local_target_moves_closer_when_the_target_leaves_the_subspace(linear_object):
    c0, A = linear_object
    rng = np.random.default_rng(1)
    window = c0[:, None] + A @ rng.normal(scale=0.02, size=(3, M + 1))
    subspace = pca_subspace(window)
    current = window[:, -1]
    # A target far outside the window's subspace (a null-space direction).
    null = pca_subspace(window, full=True).basis[:, -1]
    target = current + 400.0 * null + 20.0 * subspace.basis[:, 0]
    result = local_target(subspace.basis, subspace.mean, current, target, k, epsilon=0.8)
    assert 1 < result.eta < 1000
    assert result.psi >= 0.8
    previous = local_target(subspace.basis, subspace.mean, current, target, k, epsilon=0.8,
                            eta_max=result.eta - 1)
    assert previous.psi < 0.8  # the first eta that satisfies Algorithm 1's test
    # The accepted local target c*_i = c_i + (c* - c_i) / eta, projected.
    c_star_i = current + (target - current) / result.eta
    np.testing.assert_allclose(result.feature, project(subspace, c_star_i, k))


def test_local_target_is_capped_when_psi_rises_towards_a_limit_below_epsilon():
    """If even c_i itself is not well represented by k components, Psi increases with eta
    towards a limit < epsilon and Algorithm 1 would never stop: eta_max caps it."""
    rng = np.random.default_rng(1)
    window = rng.normal(scale=2.0, size=(2 * K, M + 1)) + 300.0  # 5 comparable directions
    subspace = pca_subspace(window)
    current = window[:, -1]
    target = current + 400.0 * pca_subspace(window, full=True).basis[:, -1]
    result = local_target(subspace.basis, subspace.mean, current, target, k, epsilon=0.8,
                          eta_max=200)
    assert result.eta == 200 and result.psi < 0.8
    with pytest.raises(ValueError, match="epsilon"):
        local_target(subspace.basis, subspace.mean, current, target, k, epsilon=1.5)


def test_control_law_and_seeded_initial_motions():
    G = np.diag([0.1, 0.2, 0.3])
    np.testing.assert_allclose(control_motion(G, np.ones(3), np.zeros(3), 0.01),
                               [-0.001, -0.002, -0.003])
    a = initialization_motions(0, M, [0.015, 0.015, 0.087])
    np.testing.assert_array_equal(a, initialization_motions(0, M, [0.015, 0.015, 0.087]))
    assert not np.allclose(a, initialization_motions(1, M, [0.015, 0.015, 0.087]))
    assert a.shape == (M, 3)
    assert np.all(np.abs(a[:, :2]) <= 0.015) and np.all(np.abs(a[:, 2]) <= 0.087)


def fixed_controller_context(controller, contour, target, iteration, status, previous_ase,
                             max_sample_error=0.0):
    context = controller.CreateDefaultContext()
    subspace = pca_subspace(np.column_stack([contour, contour + 1.0]))
    basis = np.zeros((contour.size, M + 1))  # the port's shape: M + 1 columns
    basis[:, :2] = subspace.basis
    controller.get_feature_input_port().FixValue(context, project(subspace, contour, k))
    controller.get_window_basis_input_port().FixValue(context, basis.ravel(order="F"))
    controller.get_mean_contour_input_port().FixValue(context, subspace.mean)
    controller.get_latest_contour_input_port().FixValue(context, contour)
    controller.get_target_contour_input_port().FixValue(context, target)
    controller.get_interaction_matrix_inverse_input_port().FixValue(
        context, np.full(3 * k, 1e-3))
    controller.set_progress(context, iteration, status, previous_ase, max_sample_error)
    return context


def test_controller_phases_initialise_then_servo_then_hold():
    controller = make_controller(initial_pose=(0.1, 0.2, 0.3), seed=4)
    contour = np.linspace(100, 200, 2 * K)
    context = fixed_controller_context(controller, contour, contour + 0.5, 0,
                                       ServoStatus.INITIALISING, np.nan)
    motions = controller.initialization_motions(context)
    np.testing.assert_allclose(controller.get_pose_command_output_port().Eval(context),
                               [0.1, 0.2, 0.3])
    advance_periodic(controller, context)
    np.testing.assert_allclose(controller.get_pose_command_output_port().Eval(context),
                               np.array([0.1, 0.2, 0.3]) + motions[0])
    assert controller.get_status_output_port().Eval(context)[0] == ServoStatus.INITIALISING
    advance_periodic(controller, context, M - 1)
    assert controller.iteration(context) == M
    advance_periodic(controller, context)  # first servo decision
    assert controller.get_status_output_port().Eval(context)[0] == ServoStatus.SERVOING
    # ASE stopped decreasing below 1 px: terminated, and the pose is held from now on.
    controller.set_progress(context, controller.iteration(context), ServoStatus.SERVOING,
                            0.05 - 1e-6)
    held = controller.get_pose_command_output_port().Eval(context).copy()
    advance_periodic(controller, context, 3)
    assert controller.get_status_output_port().Eval(context)[0] == ServoStatus.CONVERGED
    np.testing.assert_allclose(controller.get_pose_command_output_port().Eval(context), held)


def test_bad_target_is_a_clear_error():
    controller = make_controller()
    contour = np.linspace(100, 200, 2 * K)
    target = contour.copy()
    target[0] = np.nan
    context = fixed_controller_context(controller, contour, target, 0,
                                       ServoStatus.INITIALISING, np.nan)
    with pytest.raises(ValueError, match="target contour"):
        advance_periodic(controller, context)
    with pytest.raises(ValueError, match="latency"):
        make_controller(latency=0.0)


def linear_loop(c0, A, target_pose, tikhonov, method="pca-inverse", step_policy="constant"):
    config = ServoConfig(tikhonov=tikhonov, step_policy=step_policy)
    builder = DiagramBuilder()
    servo = builder.AddSystem(make_servo_diagram(config, method, object_length=0.3, seed=3))
    plant = builder.AddSystem(LinearContourPlant(c0, A))
    target = builder.AddSystem(ConstantVectorSource(c0 + A @ target_pose))
    builder.Connect(servo.GetOutputPort("pose_command"), plant.get_input_port())
    builder.Connect(plant.get_output_port(), servo.GetInputPort("contour"))
    builder.Connect(target.get_output_port(), servo.GetInputPort("target_contour"))
    return builder.Build(), servo, config.period


@pytest.mark.parametrize("method", ["pca-inverse", "pca-direct"])
def test_proposition_1_error_decays_by_one_minus_alpha_on_a_linear_plant(linear_object,
                                                                          method):
    """Known linear plant c = c0 + A r: after the M initial motions, every servo iteration
    gives e_{i+1} = (1 - alpha) e_i (here in contour space: ASE_{i+1} = 0.99 ASE_i)."""
    c0, A = linear_object
    diagram, servo, period = linear_loop(c0, A, np.array([0.06, -0.04, 0.25]), 1e-9, method)
    simulator = Simulator(diagram)
    ase, status = [], []
    for i in range(M + 40):
        simulator.AdvanceTo((i + 0.5) * period)
        ase.append(servo.GetOutputPort("ase").Eval(servo.GetMyContextFromRoot(simulator.get_context()))[0])
        status.append(servo.GetOutputPort("status").Eval(servo.GetMyContextFromRoot(simulator.get_context()))[0])
    assert status[M - 1] == ServoStatus.INITIALISING and status[M] == ServoStatus.SERVOING
    ratios = np.array(ase[M + 1:]) / np.array(ase[M:-1])
    np.testing.assert_allclose(ratios, 0.99, rtol=1e-6)


def test_the_adaptive_policy_grows_alpha_by_its_factor_on_a_linear_plant(linear_object):
    """The same linear plant: every step delivers the ASE decrease L_hat promised, so
    alpha grows by adaptive_increase (1.5) from the paper's 0.01 each step, up to 1:
    ASE_{i+1} / ASE_i = 1 - 0.01 x 1.5^j, then 0 (the target reached in one step)."""
    c0, A = linear_object
    diagram, servo, period = linear_loop(c0, A, np.array([0.06, -0.04, 0.25]), 1e-9,
                                         step_policy="adaptive")
    simulator = Simulator(diagram)
    ase = []
    for i in range(M + 16):
        simulator.AdvanceTo((i + 0.5) * period)
        ase.append(servo.GetOutputPort("ase").Eval(
            servo.GetMyContextFromRoot(simulator.get_context()))[0])
    ratios = np.array(ase[M + 1:]) / np.array(ase[M:-1])
    alphas = np.minimum(0.01 * 1.5 ** np.arange(ratios.size), 1.0)
    assert alphas[-1] == 1.0
    converged = ratios.size - np.argmax(alphas[::-1] < 1.0)  # the first step at alpha 1
    np.testing.assert_allclose(ratios[:converged], 1.0 - alphas[:converged], rtol=1e-6)
    assert ase[M + converged + 1] < 1e-6 * ase[M]


def test_paper_tikhonov_factor_only_slightly_slows_the_linear_decay(linear_object):
    c0, A = linear_object
    diagram, servo, period = linear_loop(c0, A, np.array([0.06, -0.04, 0.25]), 0.01)
    simulator = Simulator(diagram)
    ase = []
    for i in range(M + 30):
        simulator.AdvanceTo((i + 0.5) * period)
        ase.append(servo.GetOutputPort("ase").Eval(servo.GetMyContextFromRoot(simulator.get_context()))[0])
    ratios = np.array(ase[M + 1:]) / np.array(ase[M:-1])
    assert np.all(ratios < 1.0) and np.all(ratios > 0.99 - 1e-9)
    np.testing.assert_allclose(ratios, 0.99, atol=2e-3)


def test_motion_limit_scales_down_keeping_direction():
    limit = np.array([0.015, 0.015, 0.087])
    motion, limited = limit_motion(np.array([0.03, -0.0075, 0.0]), limit)
    assert limited
    np.testing.assert_allclose(motion, [0.015, -0.00375, 0.0])
    small = np.array([0.001, 0.0, 0.01])
    assert limit_motion(small, limit) == (pytest.approx(small), False)


def test_controller_reports_a_limited_motion():
    controller = make_controller()
    contour = np.linspace(100, 200, 2 * K)
    context = fixed_controller_context(controller, contour, contour + 50.0, M,
                                       ServoStatus.SERVOING, 10.0)
    controller.get_interaction_matrix_inverse_input_port().FixValue(context, np.full(3 * k, 1.0))
    advance_periodic(controller, context)
    assert controller.get_status_output_port().Eval(context)[0] == ServoStatus.MOTION_LIMITED
    step = controller.get_pose_command_output_port().Eval(context)
    assert np.max(np.abs(step[:2]) / 0.015) == pytest.approx(1.0) or \
        abs(step[2]) == pytest.approx(np.radians(5.0))


def test_commands_are_clamped_into_the_workspace_and_flagged():
    controller = make_controller(workspace=([-0.01, -0.01, -0.01], [0.01, 0.01, 0.01]))
    contour = np.linspace(100, 200, 2 * K)
    context = fixed_controller_context(controller, contour, contour + 50.0, M,
                                       ServoStatus.SERVOING, 10.0)
    controller.get_interaction_matrix_inverse_input_port().FixValue(context, np.full(3 * k, 1.0))
    advance_periodic(controller, context, 3)
    command = controller.get_pose_command_output_port().Eval(context)
    assert np.all(np.abs(command) <= 0.01 + 1e-15)
    assert controller.get_status_output_port().Eval(context)[0] == \
        ServoStatus.WORKSPACE_LIMITED
    with pytest.raises(ValueError, match="outside the workspace"):
        make_controller(initial_pose=(0.5, 0, 0), workspace=([-0.1] * 3, [0.1] * 3))


def test_a_reach_disc_clamps_commands_towards_its_centre():
    """A cable's held tip stays within its reach of the clamped one: a command beyond is
    moved onto the disc along the line to its centre, then into the box; a command
    the two cannot both hold (the box's corner beyond the disc) keeps the current pose."""
    from systems.workspace import PlanarWorkspace

    space = PlanarWorkspace.of(([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [0.0, 0.0], 0.5))
    np.testing.assert_allclose(space.clamp(np.array([0.6, 0.8, 0.2]), np.zeros(3)),
                               [0.3, 0.4, 0.2])  # |(0.6, 0.8)| = 1 -> 0.5, same direction
    inside = np.array([0.1, -0.2, 0.3])
    np.testing.assert_array_equal(space.clamp(inside.copy(), np.zeros(3)), inside)
    assert space.contains(np.array([0.3, 0.4, 0.0])) and not space.contains(
        np.array([0.31, 0.4, 0.0]))
    corner = PlanarWorkspace.of(([0.5, 0.0, -1.0], [1.0, 1.0, 1.0], [0.0, 0.0], 0.6))
    current = np.array([0.55, 0.1, 0.0])  # disc then box: (0.5, 0.42), 0.66 from the centre
    np.testing.assert_array_equal(corner.clamp(np.array([0.9, 0.9, 0.0]), current), current)
    with pytest.raises(ValueError, match="reach"):
        PlanarWorkspace.of(([-1.0] * 3, [1.0] * 3, [0.0, np.nan], 0.5))
    with pytest.raises(ValueError, match="outside the workspace"):
        make_controller(initial_pose=(0.6, 0.0, 0.0), workspace=space)


def test_the_cable_s_reach_keeps_the_servo_from_stretching_it():
    """The cable scenarios' servo workspace includes the held tip's reach (1.05 L around
    the clamped tip); a target beyond it is a clear error, not a torn simulation."""
    from diagrams.scenario import load_scenario
    from diagrams.station import record_contour_at

    cable = load_scenario("cable")
    space = cable.servo_workspace()
    assert space.reach_radius == pytest.approx(1.05 * cable.object.length)
    np.testing.assert_array_equal(space.reach_center, cable.object.left_tip[:2])
    assert space.contains(cable.initial_pose_array())
    beyond = space.reach_center + np.array([0.0, 1.1 * cable.object.length])
    with pytest.raises(ValueError, match="outside the workspace"):
        record_contour_at(cable, [*beyond, 0.0])


def test_servo_holds_while_contours_are_missing_and_resumes(linear_object):
    """A sensor that loses the object sends NaN: the servo holds still, says HOLDING,
    keeps its windows, and carries on with the same decay once contours return."""
    c0, A = linear_object
    config = ServoConfig(tikhonov=1e-9, step_policy="constant")
    builder = DiagramBuilder()
    servo = builder.AddSystem(make_servo_diagram(config, "pca-inverse", object_length=0.3,
                                                 seed=3))
    plant = builder.AddSystem(LinearContourPlant(c0, A))
    dropout = builder.AddSystem(_Dropout(2 * K, config.period, lost=range(M + 10, M + 15)))
    target = builder.AddSystem(ConstantVectorSource(c0 + A @ np.array([0.06, -0.04, 0.25])))
    builder.Connect(servo.GetOutputPort("pose_command"), plant.get_input_port())
    builder.Connect(plant.get_output_port(), dropout.get_input_port())
    builder.Connect(dropout.get_output_port(), servo.GetInputPort("contour"))
    builder.Connect(target.get_output_port(), servo.GetInputPort("target_contour"))
    simulator = Simulator(builder.Build())
    status, ase, pose = [], [], []
    for i in range(M + 30):
        simulator.AdvanceTo((i + 0.5) * config.period)
        context = servo.GetMyContextFromRoot(simulator.get_context())
        status.append(servo.GetOutputPort("status").Eval(context)[0])
        ase.append(servo.GetOutputPort("ase").Eval(context)[0])
        pose.append(servo.GetOutputPort("pose_command").Eval(context).copy())
    lost = list(range(M + 10, M + 15))
    assert all(status[i] == ServoStatus.HOLDING for i in lost)
    assert status[M + 16] == ServoStatus.SERVOING
    np.testing.assert_array_equal(pose[lost[0]], pose[lost[-1]])  # held still
    decisions = [a for i, a in enumerate(ase) if i >= M and i not in lost]
    ratios = np.array(decisions[1:]) / np.array(decisions[:-1])
    ratios = ratios[ratios != 1.0]  # the repeated ASE while holding
    np.testing.assert_allclose(ratios, 0.99, rtol=1e-6)  # same decay before and after


class _Dropout(LeafSystem):
    """Passes the contour through, except at the given frames where it sends NaN."""

    def __init__(self, size, period, lost):
        super().__init__()
        self._period, self._lost = period, set(lost)
        self._in = self.DeclareVectorInputPort("contour", size)
        self.DeclareVectorOutputPort("out", size, self._calc)

    def _calc(self, context, output):
        frame = int(round(context.get_time() / self._period))
        value = self._in.Eval(context)
        output.SetFromVector(np.full(value.size, np.nan) if frame in self._lost else value)


def test_initial_pose_and_initialisation_motions_are_per_context_parameters():
    controller = make_controller(seed=0)
    a, b = controller.CreateDefaultContext(), controller.CreateDefaultContext()
    motions = np.full((M, 3), 0.001)
    controller.set_initialization_motions(a, motions)
    controller.set_initial_pose(a, [0.1, -0.1, 0.2])
    np.testing.assert_array_equal(controller.initialization_motions(a), motions)
    np.testing.assert_allclose(controller.get_pose_command_output_port().Eval(a),
                               [0.1, -0.1, 0.2])
    assert not np.allclose(controller.initialization_motions(b), motions)  # independent
    np.testing.assert_array_equal(controller.get_pose_command_output_port().Eval(b), 0.0)
    with pytest.raises(ValueError, match="M x m = 5 x 3"):
        controller.set_initialization_motions(a, np.zeros((2, 3)))


def test_persistent_excitation_is_seeded_bounded_and_off_by_default():
    amplitudes = np.array([0.015, 0.015, np.radians(5.0)])
    first = excitation_motion(3, 17, 0.2, amplitudes)
    np.testing.assert_array_equal(first, excitation_motion(3, 17, 0.2, amplitudes))
    assert not np.array_equal(first, excitation_motion(3, 18, 0.2, amplitudes))
    draws = np.array([excitation_motion(0, i, 0.2, amplitudes) for i in range(200)])
    assert np.all(np.abs(draws) <= 0.2 * amplitudes) and draws.std(axis=0).min() > 0
    assert ServoConfig().excitation == 0.0  # the paper's law unless asked
    with pytest.raises(ValueError, match="excitation"):
        make_controller(excitation=-0.1)


@pytest.mark.slow
def test_excitation_keeps_the_window_informative_under_contour_noise():
    """The cable with the paper's noise (sigma = 0.01 L = 2.77 px) and alpha = 0.01, the
    paper's rule: without excitation the rule is never met in 400 iterations (measured:
    ASE 0.59 px at the cap, the cable 39 mm off); with 0.2 x the initial amplitudes it is
    (measured: iteration 187). Met on a frame within the noise's bound, the held frames
    judge it: here their largest samples are past the bound (15 px against 12.3: the cable
    22 mm off), so the run is unconfirmed, not converged."""
    from diagrams.run import run
    from diagrams.scenario import load_scenario

    results = {}
    for excitation in (0.0, 0.2):
        scenario = load_scenario("cable", robot="gantry")
        scenario.contour_noise_px, scenario.servo.excitation = 2.77, excitation
        scenario.servo.termination, scenario.servo.recoveries = "paper", 0  # the paper's loop
        scenario.max_iterations = 400
        results[excitation] = run(scenario, 0, (-0.04, -0.03, 0.5))
    assert results[0.0]["termination_iteration"] is None
    excited = results[0.2]
    assert excited["termination_iteration"] is not None and excited["iterations"] < 300
    start = excited["termination_iteration"]
    held = [(a, e) for a, e in zip(excited["ase"][start:], excited["max_sample_error_px"][start:],
                                   strict=True) if a is not None]
    ase, largest = np.median(np.array(held), axis=0)
    on_target = ase < excited["params"]["servo"]["ase_threshold"] and \
        largest <= excited["max_sample_error_bound_px"]
    assert excited["status"] == ("converged" if on_target else "unconfirmed")


@pytest.mark.parametrize("norm", ["l2", "l1"])
def test_the_thin_local_target_is_the_literal_algorithm_to_round_off(norm):
    """The servo's Algorithm 1 (the window's thin basis, the null space in closed form;
    the L1 Psi on the full basis) against the literal scan over all 2K directions, on
    windows whose target lies inside, beside and far outside the window's span, with
    the cap on eta below, at and above the etas tried first (16); and a contour at the
    window mean on its target (every projection zero: Psi = 1 at eta = 1)."""
    from systems.local_target import local_target_reference

    rng = np.random.default_rng(3)
    etas = set()
    for trial in range(40):
        A = rng.normal(scale=300.0, size=(2 * K, 3))
        poses = rng.normal(scale=0.02, size=(3, M + 1))
        window = 300.0 + A @ poses + rng.normal(scale=0.3, size=(2 * K, M + 1))
        current = window[:, -1]
        outside = rng.normal(scale=[0.0, 5.0, 50.0][trial % 3], size=2 * K)
        target = 300.0 + A @ rng.normal(scale=0.05, size=3) + outside
        full = pca_subspace(window, full=True)
        thin = pca_subspace(window)
        assert thin.basis.shape == (2 * K, M + 1) and full.basis.shape == (2 * K, 2 * K)
        basis = thin.basis if norm == "l2" else full.basis
        for eta_max in (1000, 20, 16, 3):
            expected = local_target_reference(full.basis, full.mean, current, target, k,
                                              eta_max=eta_max, norm=norm)
            result = local_target(basis, thin.mean, current, target, k, eta_max=eta_max,
                                  norm=norm)
            assert result.eta == expected.eta
            np.testing.assert_allclose(result.feature, expected.feature, rtol=1e-9, atol=1e-9)
            assert result.psi == pytest.approx(expected.psi, rel=1e-9)
            etas.add(result.eta)
    assert max(etas) > 16 and {1, 3, 16, 20} <= etas  # both parts of the scan, the caps
    with pytest.raises(ValueError, match="full"):
        local_target(thin.basis, thin.mean, current, target, k, norm="l1")
    still = np.tile(current[:, None], (1, M + 1))
    at_mean = pca_subspace(still, full=norm == "l1")
    assert local_target(at_mean.basis, at_mean.mean, current, current, k,
                        norm=norm)[1:] == (1, 1.0)


def test_the_adaptive_gain_grows_when_steps_deliver_and_shrinks_when_not():
    """Trust-region style: a step that delivered >= 25 % of the ASE decrease it promised
    earns x1.5, one that did not x0.5, within [the paper's alpha, adaptive_gain_max]."""
    from systems.control_law import adapted_gain

    config = ServoConfig(step_policy="adaptive")
    assert adapted_gain(0.1, 2.0, 1.9, 0.2, config) == pytest.approx(0.15)  # 50 % delivered
    assert adapted_gain(0.1, 2.0, 1.99, 0.2, config) == pytest.approx(0.05)  # 5 %
    assert adapted_gain(0.1, 2.0, 2.5, 0.2, config) == pytest.approx(0.05)  # it got worse
    assert adapted_gain(0.012, 2.0, 2.5, 0.2, config) == config.gain  # never below alpha
    assert adapted_gain(0.9, 2.0, 1.0, 0.2, config) == config.adaptive_gain_max
    assert adapted_gain(0.3, np.nan, 1.0, 0.2, config) == 0.3  # nothing promised yet
    with pytest.raises(ValueError, match="step_policy"):
        ServoConfig(step_policy="fast").validate()


def test_the_noise_floor_keeps_the_planned_step_above_the_noise():
    """alpha_min ||s - s*|| = margin x noise x sqrt(k); nothing without a step or with
    the noise unknown (a window still filling)."""
    from systems.control_law import noise_floor_gain

    step = np.array([30.0, -40.0, 0.0])  # ||.|| = 50 px
    assert noise_floor_gain(step, 2.0, 3.0) == pytest.approx(3.0 * 2.0 * np.sqrt(3) / 50.0)
    assert noise_floor_gain(np.zeros(3), 2.0, 3.0) == 0.0
    assert noise_floor_gain(step, np.nan, 3.0) == 0.0
    assert noise_floor_gain(step, 2.0, 0.0) == 0.0  # margin 0: no floor


@pytest.mark.parametrize("policy, arrives", [
    pytest.param("constant", False, marks=pytest.mark.slow), ("adaptive", True)])
def test_with_the_paper_s_noise_the_adaptive_policy_arrives_where_alpha_stalls(
        policy, arrives):
    """The cable (gantry, projected) with the paper's contour noise sigma = 0.01 L =
    2.77 px: the paper's alpha = 0.01 stalls far off (its steps drown in the noise, even
    after the robust loop's recoveries: ASE above 1 px); the adaptive policy, whose gain
    keeps each planned feature change 2 noise levels large, brings the contour within the
    noise of its target: the RMS sample error within twice what the noise alone makes
    (sigma sqrt 2 = 3.9 px), the ASE below 1 px. Whether it is then confirmed on the
    target is the largest-sample bound's call, which noise this large leaves marginal
    (docs/results.md, the step policies)."""
    from diagrams.run import run
    from diagrams.scenario import load_scenario

    scenario = load_scenario("cable", robot="gantry")
    scenario.contour_noise_px, scenario.servo.step_policy = 2.77, policy
    scenario.max_iterations = 300
    result = run(scenario, 0, (0.057, -0.045, 0.153))
    if arrives:
        assert result["final_ase"] < 1.0 and result["iterations"] < 40
        assert result["final_rms_sample_error_px"] < 2 * 2.77 * np.sqrt(2)
        assert result["status"] in ("converged", "unconfirmed")
    else:
        assert result["status"] == "stalled" and result["final_ase"] > 1.0


def test_the_adaptive_step_policy_converges_in_far_fewer_iterations():
    """The box, default target: the paper's constant alpha = 0.01 needs 508 iterations
    (measured, docs/results.md); the adaptive policy converges in under a tenth of that."""
    from diagrams.run import run
    from diagrams.scenario import load_scenario

    scenario = load_scenario("box")
    scenario.servo.step_policy = "adaptive"
    result = run(scenario, 0)
    assert result["status"] == "converged" and result["final_ase"] < 1.0
    assert result["iterations"] < 50


@pytest.mark.parametrize("verdict, expected", [(FrameVerdict.DUPLICATE, "recovering"),
                                               (FrameVerdict.MISSING, "lost")])
def test_a_scene_at_rest_is_told_from_a_lost_one(verdict, expected):
    """After a step too small to change the image, the camera repeats its frame: 15 in a
    row (half of lost_frames) and the servo is at rest (above 1 px: it recovers, moving
    again); frames that are missing instead end as lost after 30."""
    controller = make_controller()
    contour = np.linspace(100, 200, 2 * K)
    context = fixed_controller_context(controller, contour, contour + 30.0, M + 1,
                                       ServoStatus.SERVOING, 3.1)  # ASE 3 px
    controller.get_interaction_matrix_inverse_input_port().FixValue(context,
                                                                    np.full(3 * k, 1e-7))
    advance_periodic(controller, context)  # one step far below a pixel
    assert np.all(np.abs(controller.step(context).motion) < 1e-4)
    assert controller.phase(context) == ServoStatus.SERVOING
    controller.get_contour_valid_input_port().FixValue(context, [0.0])
    controller.get_frame_verdict_input_port().FixValue(context, [float(verdict)])
    statuses = []
    for _ in range(30):
        advance_periodic(controller, context)
        statuses.append(ServoStatus(int(controller.get_status_output_port().Eval(context)[0])))
    first = next(j for j, s in enumerate(statuses) if s != ServoStatus.HOLDING)
    assert statuses[first].name.lower() == expected
    assert first == (14 if verdict == FrameVerdict.DUPLICATE else 29)


def test_a_wrong_end_hidden_in_the_average_is_not_converged():
    """One sample 10 px off and the rest exact: an ASE of 0.1 px meets the paper's rule,
    not the bound on the largest sample error; within the bound it converges."""
    controller = make_controller(max_sample_error_px=2.0)
    target = np.linspace(100, 200, 2 * K)
    wrong_end = target.copy()
    wrong_end[-2:] += (6.0, 8.0)  # the last sample 10 px away
    context = fixed_controller_context(controller, wrong_end, target, M + 5,
                                       ServoStatus.SERVOING, 0.05)
    assert average_sample_error(wrong_end, target) == pytest.approx(0.1)
    advance_periodic(controller, context, 3)
    assert controller.phase(context) != ServoStatus.CONVERGED
    np.testing.assert_allclose(controller.get_max_sample_error_output_port().Eval(context),
                               [10.0])
    close = target.copy()
    close[-2:] += (0.6, 0.8)  # 1 px
    context = fixed_controller_context(controller, close, target, M + 5,
                                       ServoStatus.SERVOING, 0.005, max_sample_error=1.0)
    advance_periodic(controller, context)
    assert controller.phase(context) == ServoStatus.CONVERGED


def test_an_rgbd_contour_on_target_in_the_image_but_not_in_depth_is_not_converged():
    """RGB-D: every (u, v) on its target (the paper's rule met) and every depth 5 mm off:
    with servo.max_depth_error_mm = 2 the servo goes on, within it (1 mm) it converges; no
    bound (None, the default) converges on the image alone."""
    weight = 250.0
    target = np.concatenate([np.linspace(100, 200, 2 * K), np.full(K, weight * 0.8)])

    def outcome(depth_offset_m, **config):
        controller = make_controller(contour="rgbd", **config)
        seen = target + np.concatenate([np.full(2 * K, 1e-3), np.full(K, weight *
                                                                      depth_offset_m)])
        context = fixed_controller_context(controller, seen, target, M + 5,
                                           ServoStatus.SERVOING, 0.0005, 0.01)
        advance_periodic(controller, context)
        return controller.phase(context)

    assert outcome(5e-3, max_depth_error_mm=2.0) != ServoStatus.CONVERGED
    assert outcome(1e-3, max_depth_error_mm=2.0) == ServoStatus.CONVERGED
    assert outcome(5e-3) == ServoStatus.CONVERGED


def test_met_while_the_robot_lags_it_settles_where_the_contour_met_it_then_converges():
    """The rule met with the measured pose 2 cm from the command: SETTLING, the command
    becomes the measured pose (not the one the robot has not reached), held while the
    robot travels; once the robot is there (within settle_lag x the amplitudes), or at rest
    short of it, and the contour is still on target, CONVERGED. A robot that neither
    arrives nor stops: servoing again after settle_frames. Every step in the Context."""
    controller = make_controller(initial_pose=(0.1, 0.0, 0.0), settle_frames=4)
    target = np.linspace(100, 200, 2 * K)
    context = fixed_controller_context(controller, target + 0.001, target, M + 5,
                                       ServoStatus.SERVOING, 0.0005, max_sample_error=0.01)
    lagging = np.array([0.08, 0.0, 0.0])  # 2 cm short of the command, 0.1
    controller.get_measured_pose_input_port().FixValue(context, lagging)
    fresh, start = context.Clone(), context.Clone()
    advance_periodic(controller, context)
    assert controller.phase(context) == ServoStatus.SETTLING and controller.settles(context) == 1
    np.testing.assert_allclose(controller.get_pose_command_output_port().Eval(context), lagging)
    np.testing.assert_allclose(controller.get_tracking_lag_output_port().Eval(context),
                               [0.02, 0.0], atol=1e-12)
    bound = controller.lag_bound
    np.testing.assert_allclose(bound, [0.1 * 0.05 * 0.3, 0.1 * np.radians(5.0)])
    controller.get_measured_pose_input_port().FixValue(context, lagging + [bound[0] / 2, 0, 0])
    advance_periodic(controller, context)
    assert controller.phase(context) == ServoStatus.CONVERGED
    np.testing.assert_allclose(controller.get_pose_command_output_port().Eval(context), lagging)
    # The same start, a robot that neither arrives nor stops (it keeps going the other
    # way): settling gives up after settle_frames (the first among them), the servo goes on.
    advance_periodic(controller, fresh)
    for step in range(1, 4):
        controller.get_measured_pose_input_port().FixValue(fresh, lagging - [0.01 * step, 0, 0])
        advance_periodic(controller, fresh)
        assert controller.phase(fresh) == ServoStatus.SETTLING
    controller.get_measured_pose_input_port().FixValue(fresh, lagging - [0.04, 0, 0])
    advance_periodic(controller, fresh)
    assert controller.phase(fresh) not in (ServoStatus.SETTLING, ServoStatus.CONVERGED)
    assert controller.settles(fresh) == 1
    # A robot that stops short of the held pose (a loaded robot's static offset) has come
    # to rest where it will stay: converged there, the contour still on target.
    resting = start.Clone()
    advance_periodic(controller, resting)
    short = lagging - [3 * bound[0], 0, 0]
    for _ in range(2):
        controller.get_measured_pose_input_port().FixValue(resting, short)
        advance_periodic(controller, resting)
    assert controller.phase(resting) == ServoStatus.CONVERGED


def test_the_bound_and_the_lag_come_from_the_config_or_the_sensor():
    assert make_controller().max_sample_error_bound == np.inf  # none given: the paper's
    assert make_controller(max_sample_error_px=3.0).max_sample_error_bound == 3.0
    sensor_default = ServoController(ServoConfig(num_samples=K), SERVO_METHODS["pca-inverse"],
                                     k, 0.3, (0, 0, 0), None, 0, 0.5, 4.0)
    assert sensor_default.max_sample_error_bound == 4.0
    with pytest.raises(ValueError, match="sample error bound"):
        ServoController(ServoConfig(num_samples=K), SERVO_METHODS["pca-inverse"], k, 0.3,
                        (0, 0, 0), None, 0, 0.5, np.nan)
    for bad in ({"max_sample_error_px": 0.0}, {"settle_lag": 0.0}, {"settle_frames": 0},
                {"max_sample_error_px": np.nan}):
        assert ServoConfig(**bad).problems(), bad


def test_the_sensors_bounds_are_the_ones_the_committed_measurement_picks():
    """The largest-sample bound of each sensor is measured (benchmarks.reproduce
    sample_error_bounds): the committed sweep's pick is the code's default; the rule takes
    the largest floor among the runs that reached their target pose, rounded up."""
    import json

    from benchmarks.experiments.ours import chosen_bounds
    from benchmarks.tables import RESULTS
    from diagrams.sensors import Projected, Rendered

    numbers = json.loads((RESULTS / "results.json").read_text())["sample_error_bounds"]
    assert chosen_bounds(numbers) == {"projected": Projected.max_sample_error_px,
                                      "rendered": Rendered.max_sample_error_px}

    def row(floor, mm, mrad):
        return {"floor_px": floor, "position_error_mm": mm, "rotation_error_mrad": mrad}

    made_up = {"cells": {"a": {"sensor": "projected", "rows": [
        row(0.3, 1.0, 5.0), row(2.4, 4.0, 20.0), row(9.0, 30.0, 400.0)]}}}
    assert chosen_bounds(made_up) == {"projected": 3.0}  # 2.4 rounded up; 9 px not reached


def test_max_lead_bounds_how_far_the_command_runs_ahead_of_the_measured_pose():
    """Anti-windup: the last command 10 cm ahead of a robot that did not follow. With
    servo.max_lead = 1 (x the init amplitudes: 15 mm, 5 deg) the step starts 15 mm ahead
    of the measured pose (the lead's direction kept), the same motion added; with none
    (.inf, the default) it starts from the last command, as the paper integrates."""
    target = np.linspace(100, 200, 2 * K)

    def command(**config):
        controller = make_controller(initial_pose=(0.1, 0.0, 0.0), **config)
        context = fixed_controller_context(controller, target + 5.0, target, M + 5,
                                           ServoStatus.SERVOING, 10.0)
        controller.get_measured_pose_input_port().FixValue(context, np.zeros(3))
        advance_periodic(controller, context)
        return controller.get_pose_command_output_port().Eval(context).copy()

    wound, unwound = command(), command(max_lead=1.0)
    motion = wound - [0.1, 0.0, 0.0]
    assert 0 < np.max(np.abs(motion[:2])) < 0.015
    np.testing.assert_allclose(unwound, np.array([0.015, 0.0, 0.0]) + motion, atol=1e-12)
    np.testing.assert_allclose(command(max_lead=10.0), wound, atol=1e-12)  # within its lead
    for bad in (0.0, -1.0, np.nan):
        assert any("max_lead" in p for p in ServoConfig(max_lead=bad).problems()), bad
