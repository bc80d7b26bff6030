"""Servo controller: local target, one-step control law, initialisation, termination.

Paper Sect. 4.2 (local target, Algorithm 1: ``systems.local_target``), 4.4 (control
laws eqs. one-step-ctrl / one-step-ctrl-inv: ``systems.control_law``), Sect. 5 (ASE,
eq. ASE) and the Experiments' initialisation and termination rules
(``systems.termination``).

At servo iteration i the controller commands the pose ``r_{i+1} = r_i + delta_r_i`` with

* initialisation (i < M): ``delta_r_i`` is the i-th of M seeded random motions,
  uniform in [-a_t, a_t]^2 x [-a_theta, a_theta] (paper: 5 % of the object
  length and 5 degrees);
* servoing: ``delta_r_i = -alpha G_i (s_i - s*_i)`` where ``G_i`` is the
  estimator's ``interaction_matrix_inverse`` (pinv(L_hat_i) for eq.
  one-step-ctrl, L_hat_+_i for eq. one-step-ctrl-inv) and ``s*_i`` the local
  target of Algorithm 1;
* every servo motion is scaled down, if needed, to at most
  ``motion_limit_factor`` times the initialisation amplitudes per iteration
  (a safety net, not in the paper; the status says MOTION_LIMITED);
* every command is clamped into the robot's ``workspace`` (``systems.workspace``;
  status WORKSPACE_LIMITED), so the pose window holds poses the robot can reach;
* after termination it holds the pose (``hold_on_convergence``) or keeps servoing;
  the status stays CONVERGED. ``termination: paper`` is the paper's rule
  (ASE_{i-1} < threshold and ASE_i >= ASE_{i-1}); ``robust`` (the default) the same
  rule on the median of the last h frames, confirmed by ASE_i < threshold
  (``robust_termination_met``), behind the frame gate (``systems.frame_gate``);
* after ``lost_frames`` frames in a row without a usable contour: LOST (the run
  ends); when the stall detector fires, up to ``recoveries`` times a fresh burst of
  M random motions (RECOVERING) rebuilds the window before it is STALLED.

Words: a *frame* is one sampling instant (one camera frame, with or without a usable
contour); an *iteration* is a servo decision taken on a usable contour. The run's whole
evolving state is one record, ``ServoState``, stored as one discrete-state vector.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex

from systems._framework import RecordLayout, object_cache_producer
from systems.contour_window import average_sample_error, depth_error, sample_errors
from systems.control_law import (
    adapted_gain,
    control_motion,
    excitation_motion,
    initialization_motions,
    limit_motion,
    noise_floor_gain,
    normalized_control_motion,
    recovery_motion,
)
from systems.frame_gate import FrameVerdict
from systems.local_target import LocalTarget, local_target
from systems.occlusion import seen_target
from systems.servo_config import ServoConfig, ServoMethod
from systems.servo_state import MOVING, NO_LAG, REST_PX, TERMINATED, ServoState, ServoStatus
from systems.termination import (
    at_rest,
    contour_converged,
    depths_within,
    robot_at_rest,
    robust_termination_met,
    settled,
    stall_met,
    termination_met,
)
from systems.workspace import PlanarWorkspace, SpatialWorkspace


class ServoController(LeafSystem):
    """Local target + one-step control law + initialisation + termination.

    .. pydrake_system::

        name: ServoController
        input_ports:
        - feature
        - window_basis (local_target only)
        - mean_contour (local_target only)
        - target_feature (without local_target)
        - latest_contour
        - target_contour
        - interaction_matrix_inverse
        - contour_valid
        - frame_verdict (optional)
        - visibility (optional)
        - window_noise (optional)
        - measured_pose (optional)
        output_ports:
        - pose_command
        - status
        - ase
        - max_sample_error
        - depth_error
        - tracking_lag
        - local_target
        - expects_change

    Inputs come from ``PcaFeature`` (``feature``, ``basis``, ``mean_contour``,
    ``latest_contour``, ``contour_valid``: when the last frame had no usable contour
    the controller holds the pose, says HOLDING, and resumes where it was when
    contours return; ``window_noise``: the window's contour noise, the adaptive step
    policy's gain floor), the ``InteractionMatrixEstimator``
    (``interaction_matrix_inverse``, m x k column-major) and the final target
    contour c* (2K). ``pose_command`` is r_{i+1} (x, y, theta; metres, radians; or spatial),
    ``status`` a ``ServoStatus`` code, ``ase`` ASE_i in pixels (NaN before the
    first decision), ``max_sample_error`` its largest sample distance from the target's
    (px), ``depth_error`` the same contour's RMS depth difference from the target's (m;
    NaN for 2-D contours), ``tracking_lag`` how far the robot's ``measured_pose`` was from
    the command at the decision (m, rad; NaN without a measured pose), ``local_target``
    s*_i. ``visibility`` (the frame gate's, optional: all seen when unconnected): which
    samples of ``latest_contour`` the sensor saw; the ASE, the largest sample error and the
    depth error are those of the seen samples (the others are the PCA window's model,
    ``systems.occlusion``), and a frame withheld as OCCLUDED makes the status OCCLUDED.

    Termination (either rule) also needs the largest sample error within its bound (an
    average hides a wrong end), and the robot where its command is (a lag within
    ``settle_lag`` x the initial amplitudes): met while the robot lags, the controller
    commands the pose the robot was at (SETTLING) and confirms the contour there once the
    robot has arrived (CONVERGED), or servos on (after ``settle_frames`` frames without
    arriving, or when the settled contour is no longer on the target).

    Baselines (a method whose feature is not PCA): the feature target s* is the
    ``target_feature`` input (Fourier coefficients or image moments of c*) instead
    of Algorithm 1 on the PCA subspace; with normalised control the motion is the
    normalised direction of -G (s - s*) times that step, in units of the
    initialisation amplitudes (``normalized_control_motion``), as the paper's
    comparison does. Initialisation, ASE, termination, limits and holding are the
    same for every method.

    Timing: the PCA feature and the estimator sample at t_i = i * period; this
    controller decides at t_i + ``latency`` (the computation delay of a real
    loop; 0 < latency < period), from their freshly updated outputs, and stores
    the decision in its discrete state: one ``ServoState`` record (the command, the
    iteration and frame counts, ASE_i, the status, s*_i and the run's bookkeeping),
    so one cache ticket covers all of it. The M initialisation motions are a numeric
    parameter (seeded). All outputs read the record only, so they are constant
    between decisions.

    Stall (beyond the paper's rule, which cannot end a run that never gets below the
    threshold): when the best ASE has not improved by ``stall_tolerance`` for
    ``stall_iterations`` iterations, the status becomes STALLED and the pose is held.
    """

    def __init__(self, config: ServoConfig, method: ServoMethod, num_features: int,
                 object_length: float, initial_pose, workspace, seed: int,
                 camera_resolution_px: float = 0.5, max_sample_error_px: float = np.inf):
        """``config``: the servo parameters (alpha, Algorithm 1's epsilon, eta_max and
        norm, termination, stall, motion limit, excitation, period and latency);
        ``method``: the local target of Algorithm 1 (PCA) or the feature stage's target
        (baselines), plain or normalised control; ``num_features``: k; ``object_length``
        scales the initial motions (``ServoConfig.motion_amplitudes``);
        ``initial_pose``: r_0; ``workspace``: a ``PlanarWorkspace`` (or what
        ``PlanarWorkspace.of`` takes: None, unbounded; (lower, upper) box of planar poses;
        (lower, upper, reach centre, reach radius)); ``seed``: of the initial motions and
        the excitation; ``camera_resolution_px``: the smallest image motion (px per contour
        point) the sensor shows (0: any motion changes the contour, e.g. an exact
        projection; a camera's pixels: about half a pixel), which tells a servo at rest
        from a camera that stopped responding; ``max_sample_error_px``: the sensor's bound
        on the largest sample error at termination, used when the config's
        ``max_sample_error_px`` is None (.inf: none). The config's ``motion_dimension`` picks the
        poses: planar (x, y, theta) moved by planar motions, or spatial ones (position and
        unit quaternion, moved by world-frame twists; ``workspace`` then a
        ``SpatialWorkspace`` or what its ``of`` takes)."""
        super().__init__()
        config = config.validated_copy()
        self._config = config
        self._space = pose_space = config.pose_space
        self._amplitudes = config.motion_amplitudes(object_length)
        # The random motions (initialisation, excitation, recovery) only move the DoFs the
        # servo commands (``ServoConfig.dofs``): the others hold.
        self._excited = self._amplitudes * config.dof_mask
        self._motion_limit = config.motion_limit_factor * self._amplitudes
        self._lead_limit = config.max_lead * self._amplitudes
        self._local_target = method.feature == "pca"
        normalized = method.normalized_control or config.control == "normalized"
        self._normalized_step = config.normalized_step if normalized else None
        self._seed = seed
        initial_pose = pose_space.validated(initial_pose)
        self._workspace = SpatialWorkspace.of(workspace, initial_pose[3:]) if \
            pose_space.spatial else PlanarWorkspace.of(workspace)
        if not self._workspace.contains(initial_pose):
            raise ValueError(f"initial pose {initial_pose} is outside the workspace")
        self._K, self._k, self._M = config.num_samples, num_features, config.window_size
        self._m = pose_space.dimension
        self._robust = config.termination == "robust"
        self._adaptive = config.step_policy == "adaptive"
        self._static_frames = max(3, config.lost_frames // 2)
        if not (np.isfinite(camera_resolution_px) and camera_resolution_px >= 0):
            raise ValueError(f"camera resolution must be finite and >= 0 px, got "
                             f"{camera_resolution_px}")
        # An image motion below a micro-pixel is round-off, not motion (a servo whose law
        # has decayed to a fixed point): its repeated frames are rest, not a frozen camera.
        self._resolution = max(float(camera_resolution_px), REST_PX)
        bound = config.max_sample_error_px if config.max_sample_error_px is not None else \
            max_sample_error_px
        if not (bound > 0):  # NaN fails too
            raise ValueError(f"the largest sample error bound must be > 0 px (.inf: none), "
                             f"got {bound}")
        self._sample_bound = float(bound)
        self._depth_bound = np.inf if config.max_depth_error_mm is None else \
            1e-3 * float(config.max_depth_error_mm)  # m
        # The lag a converged robot may have: translation (m) and rotation (rad).
        self._lag_bound = config.settle_lag * self._amplitudes[[0, -1]]
        n_coords = config.contour_size

        self._feature_port = self.DeclareVectorInputPort("feature", num_features)
        if self._local_target:
            self._basis_columns = n_coords if config.local_target_norm == "l1" else min(
                n_coords, self._M + 1)
            self._basis_port = self.DeclareVectorInputPort(
                "window_basis", n_coords * self._basis_columns)
            self._mean_port = self.DeclareVectorInputPort("mean_contour", n_coords)
        else:
            self._target_feature_port = self.DeclareVectorInputPort("target_feature",
                                                                    num_features)
        self._latest_port = self.DeclareVectorInputPort("latest_contour", n_coords)
        self._target_port = self.DeclareVectorInputPort("target_contour", n_coords)
        self._inverse_port = self.DeclareVectorInputPort(
            "interaction_matrix_inverse", self._m * num_features)
        self._valid_port = self.DeclareVectorInputPort("contour_valid", 1)
        # The frame gate's verdict (optional): tells a repeated frame from a missing one.
        self._verdict_port = self.DeclareVectorInputPort("frame_verdict", 1)
        # The frame gate's (optional): which samples of the latest contour were seen.
        self._visibility_port = self.DeclareVectorInputPort("visibility", config.num_samples)
        # The PCA window's noise level (optional): the adaptive policy's gain floor.
        self._noise_port = self.DeclareVectorInputPort("window_noise", 1)
        # The robot's measured pose (optional): converged only where the command is.
        self._measured_port = self.DeclareVectorInputPort("measured_pose", pose_space.size)

        history = config.termination_median if self._robust else 1
        self._layout = RecordLayout(ServoState, {
            "pose": pose_space.size, "local_target": num_features, "history": history,
            "max_history": history, "motion": self._m, "lag": 2})
        self._initial_state = ServoState(
            pose=initial_pose, local_target=np.zeros(num_features),
            history=np.full(history, np.nan), max_history=np.full(history, np.nan),
            gain=config.gain, motion=np.zeros(self._m), lag=np.array(NO_LAG))
        self._state_index = self.DeclareDiscreteState(self._layout.pack(self._initial_state))
        motions = initialization_motions(seed, self._M, self._excited)
        self._motions_param = self.DeclareNumericParameter(BasicVector(motions.ravel()))
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, config.latency, self._decide)

        state_ticket = self.discrete_state_ticket(self._state_index)
        tickets = {port.ticket() for port in (
            self.get_input_port(j) for j in range(self.num_input_ports()))}
        tickets |= {state_ticket, self.numeric_parameter_ticket(
            NumericParameterIndex(self._motions_param))}
        self._step_cache = self.DeclareCacheEntry(
            "servo step", object_cache_producer(self._calc_step), tickets)

        def field_output(name, size, value_of):
            def calc(context, output):
                output.SetFromVector(value_of(self.state(context)))
            return self.DeclareVectorOutputPort(name, size, calc, {state_ticket})

        self._command_port = field_output("pose_command", pose_space.size, lambda s: s.pose)
        self._status_port = field_output("status", 1, lambda s: [float(
            (ServoStatus.OCCLUDED if s.occluded else ServoStatus.HOLDING)
            if s.holding and s.status != ServoStatus.LOST else s.status)])
        self._ase_port = field_output("ase", 1, lambda s: [s.ase])
        self._max_sample_error_port = field_output("max_sample_error", 1,
                                                   lambda s: [s.max_sample_error])
        self._lag_port = field_output("tracking_lag", 2, lambda s: s.lag)
        self._depth_error_port = field_output("depth_error", 1, lambda s: [s.depth_error])
        self._local_target_port = field_output("local_target", num_features,
                                               lambda s: s.local_target)
        # Whether the last step should change the next frame (the frame gate's input: a
        # repeat of the previous frame is then a camera that did not respond, no frame).
        self._expects_change_port = field_output(
            "expects_change", 1, lambda s: [float(s.planned_px > self._resolution)])

    # Port accessors.
    def get_feature_input_port(self):
        return self._feature_port

    def get_window_basis_input_port(self):
        return self._basis_port

    def get_mean_contour_input_port(self):
        return self._mean_port

    def get_target_feature_input_port(self):
        return self._target_feature_port

    def get_latest_contour_input_port(self):
        return self._latest_port

    def get_target_contour_input_port(self):
        return self._target_port

    def get_interaction_matrix_inverse_input_port(self):
        return self._inverse_port

    def get_contour_valid_input_port(self):
        return self._valid_port

    def get_frame_verdict_input_port(self):
        return self._verdict_port

    def get_visibility_input_port(self):
        return self._visibility_port

    def get_window_noise_input_port(self):
        return self._noise_port

    def get_measured_pose_input_port(self):
        return self._measured_port

    def get_pose_command_output_port(self):
        return self._command_port

    def get_status_output_port(self):
        return self._status_port

    def get_ase_output_port(self):
        return self._ase_port

    def get_max_sample_error_output_port(self):
        return self._max_sample_error_port

    def get_tracking_lag_output_port(self):
        return self._lag_port

    def get_depth_error_output_port(self):
        return self._depth_error_port

    def get_local_target_output_port(self):
        return self._local_target_port

    def get_expects_change_output_port(self):
        return self._expects_change_port

    # Context access.
    def state(self, context) -> ServoState:
        """The record in ``context``."""
        return self._layout.unpack(context.get_discrete_state(self._state_index).get_value())

    def set_state(self, context, state: ServoState) -> None:
        context.SetDiscreteState(self._state_index, self._layout.pack(state))

    def step(self, context) -> ServoState:
        """The record the next event will store, from the current inputs and state."""
        return self._step_cache.Eval(context)

    def iteration(self, context) -> int:
        """Number of iterations (decisions on a usable contour) so far."""
        return self.state(context).iteration

    def frame(self, context) -> int:
        """Number of frames (decision instants, with or without a contour) so far."""
        return self.state(context).frame

    def termination_frame(self, context) -> int | None:
        """The frame at which the termination was first met, or None."""
        frame = self.state(context).termination_frame
        return None if frame < 0 else frame

    def recoveries(self, context) -> int:
        """Recoveries (re-excitations after a stall) started so far."""
        return self.state(context).recoveries

    def settles(self, context) -> int:
        """Times the termination was met with the robot away from its command."""
        return self.state(context).settles

    @property
    def max_sample_error_bound(self) -> float:
        """The bound on the largest sample error at termination (px; inf: none)."""
        return self._sample_bound

    @property
    def lag_bound(self) -> np.ndarray:
        """The lag a converged robot may have: (translation m, rotation rad)."""
        return self._lag_bound.copy()

    def phase(self, context) -> ServoStatus:
        """The servo's phase (the last status decided with a contour, or LOST)."""
        return self.state(context).status

    def initialization_motions(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._motions_param).get_value().reshape(
            self._M, self._m)

    def set_initialization_motions(self, context, motions: np.ndarray) -> None:
        motions = np.asarray(motions, dtype=float)
        if motions.shape != (self._M, self._m):
            raise ValueError(f"initialisation motions must be M x m = {self._M} x {self._m}")
        context.get_mutable_numeric_parameter(self._motions_param).SetFromVector(motions.ravel())

    def set_initial_pose(self, context, pose) -> None:
        self.set_state(context, dataclasses.replace(
            self.state(context), pose=self._space.validated(pose)))

    def set_progress(self, context, iteration: int, phase: ServoStatus, ase: float,
                     max_sample_error: float = 0.0) -> None:
        """Put the servo at ``iteration`` in ``phase`` with ASE_{i-1} = ``ase`` and its
        largest sample error ``max_sample_error`` (to start a context mid-run, e.g. in
        tests or after a restart)."""
        state = self.state(context)
        self.set_state(context, dataclasses.replace(
            state, iteration=iteration, status=phase, ase=float(ase),
            max_sample_error=float(max_sample_error),
            history=np.full(state.history.size, float(ase)),
            max_history=np.full(state.history.size, float(max_sample_error))))

    # The step: from the record in the Context (``previous``) to the next one.
    def _calc_step(self, context, value):
        previous = self.state(context)
        if self._valid_port.HasValue(context) and self._valid_port.Eval(context)[0] < 0.5:
            occluded = self._verdict_port.HasValue(context) and \
                self._verdict_port.Eval(context)[0] == FrameVerdict.OCCLUDED
            value.set_value(dataclasses.replace(
                self._step_without_contour(context, previous), occluded=occluded))
        else:
            value.set_value(self._step_with_contour(context, previous))

    def _hold(self, previous: ServoState, draft: ServoState, status: ServoStatus,
              holding_run: int = 0) -> ServoState:
        """Stay at r_i (a step of no motion: the next frame may repeat this one)."""
        if status not in (ServoStatus.HOLDING, ServoStatus.LOST):
            draft = dataclasses.replace(draft, planned_px=0.0)
        return self._decided(previous, draft, status, previous.pose, holding_run=holding_run)

    def _move(self, previous: ServoState, draft: ServoState, motion: np.ndarray,
              status: ServoStatus) -> ServoState:
        """A motion that is not the control law's (initialisation, recovery), within the
        workspace: a random one of the initial amplitudes, which the camera sees."""
        command = self._workspace.clamp(self._space.step(previous.pose, motion),
                                        previous.pose)
        return self._decided(previous, dataclasses.replace(draft, planned_px=np.inf), status,
                             command)

    def _decided(self, previous: ServoState, draft: ServoState, status: ServoStatus,
                 command: np.ndarray, target: np.ndarray | None = None,
                 holding_run: int = 0) -> ServoState:
        """The next record: ``draft`` (``previous`` with this frame's bookkeeping) after a
        decision of ``status`` to ``command``. Without a usable contour (HOLDING, LOST)
        only the frame and hold counts change (and LOST, which ends the run): pose,
        iteration, ASE and phase resume as they were when contours return."""
        frame = previous.frame + 1
        if status in (ServoStatus.HOLDING, ServoStatus.LOST):
            return dataclasses.replace(
                previous, frame=frame, holding=True, holding_run=holding_run,
                status=ServoStatus.LOST if status == ServoStatus.LOST else previous.status)
        terminated = previous.termination_frame
        if status in TERMINATED and terminated < 0:
            terminated = previous.frame
        return dataclasses.replace(
            draft, pose=command, motion=self._space.difference(previous.pose, command),
            status=status,
            iteration=previous.iteration + 1, frame=frame, holding=False, occluded=False,
            holding_run=0,
            termination_frame=terminated,
            local_target=np.zeros(self._k) if target is None else target)

    def _step_without_contour(self, context, previous: ServoState) -> ServoState:
        """No usable contour this frame: hold; lost after ``lost_frames`` in a row, or,
        when the servo hardly moved and the camera shows the same frame, frame after
        frame, the scene is at rest (a fixed point the image cannot resolve)."""
        held = previous.holding_run + 1
        if previous.status == ServoStatus.SETTLING and self._repeated(context):
            # The robot stopped where it was sent: the last contour is still the scene's.
            settling = dataclasses.replace(previous, lag=self._lag(context, previous))
            decided = self._settling(previous, settling)
            return decided if decided is not None else self._hold(
                previous, dataclasses.replace(settling, settle_start=-1), ServoStatus.SERVOING)
        if self._scene_at_rest(context, held, previous):
            if self._on_target(previous):
                return self._hold(previous, previous, ServoStatus.CONVERGED)
            return self._stuck(previous, previous)
        lost = held >= self._config.lost_frames and previous.status not in (
            *TERMINATED, ServoStatus.STALLED, ServoStatus.SETTLING)
        return self._hold(previous, previous,
                          ServoStatus.LOST if lost else ServoStatus.HOLDING, holding_run=held)

    def _step_with_contour(self, context, previous: ServoState) -> ServoState:
        """Initialisation, termination, stall and recovery, else the servo's motion."""
        contour = np.asarray(self._latest_port.Eval(context))
        target = np.asarray(self._target_port.Eval(context))
        if target.shape != contour.shape or not np.all(np.isfinite(target)):
            raise ValueError("the target contour must be finite pixel coordinates, as many "
                             "as the contour's")
        if not np.all(np.isfinite(contour)):
            raise RuntimeError("the servo controller decided before any contour was sampled: "
                               "its latency must be > 0 after the PCA feature's sampling")
        i, config, threshold = previous.iteration, self._config, self._config.ase_threshold
        seen = np.asarray(self._visibility_port.Eval(context)) > 0.5 if \
            self._visibility_port.HasValue(context) else np.ones(self._K, dtype=bool)
        ase = average_sample_error(contour, target, self._K, seen)
        largest = float(np.max(sample_errors(contour, target, self._K)[seen]))
        draft = dataclasses.replace(
            previous, ase=ase, max_sample_error=largest, lag=self._lag(context, previous),
            depth_error=depth_error(contour, target, self._K, config.depth_weight, seen))
        if ase < previous.best_ase * (1.0 - config.stall_tolerance):
            draft = dataclasses.replace(draft, best_ase=ase, best_iteration=i)
        if i < self._M:  # initialisation: the i-th random motion
            return self._move(previous, draft, self.initialization_motions(context)[i],
                              ServoStatus.INITIALISING)
        if self._robust:
            met = robust_termination_met(previous.history, ase, threshold)
        else:
            met = i > self._M and termination_met(previous.ase, ase, threshold)
        # No wrong end hidden in the average: the largest sample error within the bound
        # too, on the same frames' median as the ASE (one noisy frame does not decide),
        # confirmed by the frame itself (the pose held from here on is this frame's).
        largest_now = np.concatenate([previous.max_history[1:], [largest]])
        met = met and max(float(np.median(largest_now)), largest) <= self._sample_bound \
            and depths_within(draft.depth_error, self._depth_bound)
        draft = dataclasses.replace(draft, history=np.concatenate([previous.history[1:],
                                                                    [ase]]),
                                    max_history=largest_now)
        if previous.status == ServoStatus.SETTLING:
            decided = self._settling(previous, draft)
            if decided is not None:
                return decided
            met, draft = False, dataclasses.replace(draft, settle_start=-1)  # servo on
        # Once met, the phase stays; a first meeting on a frame at or above the threshold
        # (the paper's rule can be met so) is not convergence.
        terminated = previous.status if previous.status in TERMINATED else (
            (ServoStatus.CONVERGED if ase < threshold else
             ServoStatus.TERMINATED_ABOVE_THRESHOLD) if met else None)
        if terminated == ServoStatus.CONVERGED and previous.status not in TERMINATED and \
                not settled(draft.lag, self._lag_bound):
            return self._settle(context, previous, draft)
        recovering = previous.recovery_start >= 0 and i < previous.recovery_start + self._M
        if recovering and terminated is None:
            return self._recovery(previous, draft)
        if terminated is None and (previous.status == ServoStatus.STALLED or stall_met(
                i, previous.best_iteration, self._M, config.stall_iterations)):
            return self._stuck(previous, draft)
        if terminated is not None and config.hold_on_convergence:
            return self._hold(previous, draft, terminated)
        if not seen.all() and self._local_target:  # the hidden samples as the model sees them
            target = seen_target(target, seen, np.asarray(self._mean_port.Eval(context)),
                                 self._basis(context, target.size),
                                 config.coordinates_per_sample)
        return self._servo_motion(context, previous, draft, contour, target, terminated)

    def _basis(self, context, size: int) -> np.ndarray:
        """The window's PCA basis (``size`` rows), as its port gives it column by column."""
        return np.asarray(self._basis_port.Eval(context)).reshape(
            size, self._basis_columns, order="F")

    def _servo_motion(self, context, previous: ServoState, draft: ServoState,
                      contour: np.ndarray, target: np.ndarray,
                      terminated: ServoStatus | None) -> ServoState:
        """The control law's step towards Algorithm 1's local target (or the baseline's
        feature target), with the step policy's gain, excitation and limits;
        ``terminated``: the phase if the termination was met (the servo keeps moving after
        it without ``hold_on_convergence``)."""
        config = self._config
        feature = np.asarray(self._feature_port.Eval(context))
        if self._local_target:
            target_i = local_target(self._basis(context, contour.size),
                                    np.asarray(self._mean_port.Eval(context)), contour, target,
                                    self._k, config.local_target_threshold,
                                    config.local_target_eta_max, config.local_target_norm)
        else:
            target_i = LocalTarget(np.asarray(self._target_feature_port.Eval(context)), 0, 1.0)
        G = np.asarray(self._inverse_port.Eval(context)).reshape(self._m, self._k, order="F")
        gain = self._step_gain(context, previous, draft.ase, feature - target_i.feature)
        if self._normalized_step is None:
            motion = control_motion(G, feature, target_i.feature, gain)
            planned = gain * float(np.linalg.norm(feature - target_i.feature))
        else:
            motion = normalized_control_motion(G, feature, target_i.feature,
                                               self._normalized_step, self._amplitudes)
            direction = float(np.linalg.norm(G @ (feature - target_i.feature) /
                                             self._amplitudes))
            planned = self._normalized_step * float(np.linalg.norm(
                feature - target_i.feature)) / direction if direction > 0 else 0.0
        if config.excitation > 0:
            motion = motion + excitation_motion(self._seed, previous.iteration,
                                                config.excitation, self._excited)
        status = ServoStatus.SERVOING if terminated is None else terminated
        if self._robust and terminated is None and at_rest(motion, self._amplitudes):
            # A fixed point: no motion will change the next frame. On the target the ASE
            # has stopped decreasing (terminated); off it the servo is stuck.
            if not self._on_target(draft):
                return self._stuck(previous, draft)
            if not settled(draft.lag, self._lag_bound):
                return self._settle(context, previous, draft)
            if config.hold_on_convergence:
                return self._hold(previous, draft, ServoStatus.CONVERGED)
            status = terminated = ServoStatus.CONVERGED
        limited_motion, limited = limit_motion(motion, self._motion_limit)
        pose = self._unwound(context, previous.pose)
        unclamped = self._space.step(pose, limited_motion)
        command = self._workspace.clamp(unclamped, pose)
        executed = self._space.difference(pose, command)
        # The linear model's promise: the step moves gain / eta of the way to c*.
        size = float(np.linalg.norm(motion))
        promised = gain / max(target_i.eta, 1) * draft.ase * (
            float(np.linalg.norm(executed)) / size if size > 0 else 0.0)
        if terminated is None:
            if np.any(command != unclamped):
                status = ServoStatus.WORKSPACE_LIMITED
            elif limited:
                status = ServoStatus.MOTION_LIMITED
        # The image motion it plans, as executed (limited, clamped), per contour point; a
        # motion at rest (the law at a fixed point: an estimate decayed to round-off) none.
        planned *= 0.0 if at_rest(executed, self._amplitudes) else \
            float(np.linalg.norm(executed)) / size
        draft = dataclasses.replace(draft, gain=gain, promised=promised,
                                    planned_px=planned / np.sqrt(self._K))
        return self._decided(previous, draft, status, command, target_i.feature)

    def _step_gain(self, context, previous: ServoState, ase: float,
                   feature_step: np.ndarray) -> float:
        """alpha_i: the paper's constant alpha, or the adaptive policy's (trust region on
        the last step's promise, floored by the window's noise)."""
        gain, config = previous.gain, self._config
        if not self._adaptive:
            return gain
        if previous.iteration > self._M and previous.status != ServoStatus.RECOVERING:
            gain = adapted_gain(gain, previous.ase, ase, previous.promised, config)
        if self._noise_port.HasValue(context):
            floor = noise_floor_gain(feature_step, float(self._noise_port.Eval(context)[0]),
                                     config.adaptive_noise_margin)
            gain = min(max(gain, floor), config.adaptive_gain_max)
        return float(gain)

    def _stuck(self, previous: ServoState, draft: ServoState) -> ServoState:
        """A fresh burst of M random motions (RECOVERING), or STALLED (held) when the
        recoveries are spent."""
        if previous.status == ServoStatus.STALLED or \
                draft.recoveries >= self._config.recoveries:
            return self._hold(previous, draft, ServoStatus.STALLED)
        draft = dataclasses.replace(draft, recoveries=draft.recoveries + 1,
                                    recovery_start=previous.iteration)
        return self._recovery(previous, draft)

    def _recovery(self, previous: ServoState, draft: ServoState) -> ServoState:
        """This iteration's motion of the burst; the stall clock restarts after it."""
        motion = recovery_motion(self._seed, draft.recoveries,
                                 previous.iteration - draft.recovery_start, self._excited)
        draft = dataclasses.replace(draft, best_ase=np.inf,
                                    best_iteration=draft.recovery_start + self._M)
        return self._move(previous, draft, motion, ServoStatus.RECOVERING)

    def _on_target(self, state: ServoState) -> bool:
        """Whether the record's last contour was on the target (ASE and largest sample)."""
        return contour_converged(state.ase, state.max_sample_error, self._config.ase_threshold,
                                 self._sample_bound, state.depth_error, self._depth_bound)

    def _measured(self, context) -> np.ndarray | None:
        """The robot's measured pose (None: not connected, or not finite)."""
        if not self._measured_port.HasValue(context):
            return None
        measured = np.asarray(self._measured_port.Eval(context), dtype=float)
        return measured if np.all(np.isfinite(measured)) else None

    def _lag(self, context, previous: ServoState) -> np.ndarray:
        """How far the measured pose is from the last command (m, rad; NaN: not known)."""
        measured = self._measured(context)
        return np.array(NO_LAG) if measured is None else \
            self._space.distance(previous.pose, measured)

    def _unwound(self, context, pose: np.ndarray) -> np.ndarray:
        """The pose a servo step starts from: the last command ``pose``, its lead on the
        measured pose bounded by ``max_lead`` (anti-windup: the command of a robot that
        cannot follow does not run on ahead of it)."""
        if not np.all(np.isfinite(self._lead_limit)) or \
                (measured := self._measured(context)) is None:  # the default reads no port
            return pose
        lead, _ = limit_motion(self._space.difference(measured, pose), self._lead_limit)
        return self._space.step(measured, lead)

    def _settle(self, context, previous: ServoState, draft: ServoState) -> ServoState:
        """The rule met with the robot away from its command: send it no further than the
        pose it was at when the contour met the rule, and confirm there (SETTLING)."""
        measured = np.asarray(self._measured_port.Eval(context), dtype=float)
        command = self._workspace.clamp(self._space.validated(measured), previous.pose)
        draft = dataclasses.replace(draft, settle_start=previous.frame,
                                    settles=previous.settles + 1, planned_px=0.0)
        return self._decided(previous, draft, ServoStatus.SETTLING, command)

    def _settling(self, previous: ServoState, draft: ServoState) -> ServoState | None:
        """A frame while SETTLING: converged once the robot has arrived, or come to rest
        short of the held pose (a loaded robot's static offset: a bent cable pulls the
        gantry's PD a few mm off), with the contour on the target; still settling (held)
        while it travels, for ``settle_frames``; else None: the servo goes on (the settled
        contour is off the target, or the robot neither arrived nor stopped)."""
        arrived = settled(draft.lag, self._lag_bound) or robot_at_rest(
            previous.lag, draft.lag, self._lag_bound)
        if arrived and self._on_target(draft):
            return self._hold(previous, dataclasses.replace(draft, settle_start=-1),
                              ServoStatus.CONVERGED)
        if not arrived and previous.frame - previous.settle_start < self._config.settle_frames:
            return self._hold(previous, draft, ServoStatus.SETTLING)
        return None

    def _repeated(self, context) -> bool:
        """Whether the frame gate withheld this frame as a repeat of the previous one."""
        return self._verdict_port.HasValue(context) and \
            self._verdict_port.Eval(context)[0] == FrameVerdict.DUPLICATE

    def _scene_at_rest(self, context, held: int, previous: ServoState) -> bool:
        """Robust loop: ``static_frames`` repeated frames in a row (the frame gate's
        DUPLICATE) after a servo step the camera cannot resolve (its planned image motion
        at most the camera resolution). A camera that repeats a frame now and then does
        not do it 15 times in a row; a servo whose step no longer changes the image would
        otherwise wait for a new frame forever. After a step the camera should have seen,
        repeated frames are a camera that stopped responding, not rest: the servo holds
        (and is lost after ``lost_frames``)."""
        if not (self._robust and self._verdict_port.HasValue(context)) or \
                previous.iteration <= self._M or previous.status not in MOVING:
            return False
        if self._verdict_port.Eval(context)[0] != FrameVerdict.DUPLICATE or \
                held < self._static_frames:
            return False
        return previous.planned_px <= self._resolution

    def _decide(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(
            self._layout.pack(self.step(context)))
