"""The servo subdiagram: PCA feature -> interaction matrix estimator -> controller.

Any plant or sensor, simulated or real, plugs into the same three ports. A sensor
that has no usable contour in a frame sends NaN coordinates: the windows skip that
frame and the controller holds the pose (status HOLDING) until contours return. The
frame gate (``systems.frame_gate``) withholds repeated and outlier frames the same
way (with ``termination: robust``)::

    contour -> [FrameGate] -> [PcaFeature] --s, S, U, c_bar, c_i--> [ServoController] -->
    target_contour --'------------------------------------------->        ^  pose_command
                             [InteractionMatrixEstimator] --G_i-----------'
                 pose_command (or measured pose) --> pose

``ContourCompletion`` (``servo.occlusion: complete`` only) fills the samples a sensor
could not see from the PCA window's model and tells the gate and the controller which
were seen (``systems.occlusion``).

All stages sample at the same servo period (default one 30 fps camera frame),
at the same instants, so the contour window and the pose window stay paired.

The baselines of the paper's comparisons (``--method fourier | moments``) are
drop-in replacements of the feature stage, behind the same ports::

    fourier: contour --> [FourierFeature] --s, s*, window--> [InteractionMatrixEstimator]
                                                            (direct) --> [ServoController]
    moments: contour --> [ImageMomentsFeature] --s, s*, analytic L^-1--> [ServoController]
                                 ^--- pose_command (the calibrated camera needs the pose)

The controller then takes s* from the feature stage (no local target) and moves by
the normalised control direction times a fixed step (``normalized_control``).
"""


import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

from systems.camera_model import PinholeCamera
from systems.fourier_feature import FourierFeature
from systems.frame_gate import FrameGate
from systems.image_moments import ImageMomentsFeature
from systems.interaction_matrix_estimator import InteractionMatrixEstimator
from systems.occlusion import ContourCompletion
from systems.pca_feature import PcaFeature
from systems.servo_config import (
    SERVO_METHODS,
    ServoConfig,
    method_problems,
    servo_method,
)
from systems.servo_controller import ServoController

__all__ = ["SERVO_METHODS", "ServoConfig", "make_servo_diagram"]


def make_servo_diagram(config: ServoConfig, method: str, object_length: float,
                       initial_pose=(0.0, 0.0, 0.0), seed: int = 0,
                       measured_pose_input: bool = False, workspace=None,
                       closed_contour: bool = True, camera: PinholeCamera | None = None,
                       plane_height: float | None = None,
                       camera_resolution_px: float = 0.5,
                       max_sample_error_px: float = np.inf) -> Diagram:
    """Build the servo subdiagram.

    .. pydrake_system::

        name: ContourServo
        input_ports:
        - contour
        - target_contour
        - pose (only if measured_pose_input)
        - measured_pose (optional)
        output_ports:
        - pose_command
        - status
        - ase
        - max_sample_error
        - depth_error
        - tracking_lag
        - feature
        - local_target
        - explained_variance (pca only)
        - interaction_matrix
        - frame_counts

    Args:
        config: the servo parameters (validated here); its ``motion_dimension`` m (3
            planar, 6 spatial: world-frame twists integrated on SO(3), ``pose_command``
            and ``pose`` then carry position and unit quaternion, 7 values).
        method: one of ``SERVO_METHODS`` (pca-inverse, pca-direct, pca-broyden,
            fourier, moments): which stages are wired.
        object_length: characteristic length of the object (m), which scales the
            initial random motions (paper: +- 5 % of it).
        initial_pose: the pose r_0 the robot starts at: planar (x, y, theta), or
            spatial (x, y, z, qw, qx, qy, qz) when ``config.motion_dimension`` is 6.
        seed: seed of the initial random motions.
        measured_pose_input: if True, the estimator's pose window is fed from a
            ``pose`` input port (the measured end-effector pose); otherwise from
            the commanded pose, as the paper assumes (r_{i+1} = r_i + dr_i).
        workspace: a ``PlanarWorkspace`` (box of planar poses, reach disc), (lower,
            upper), or None; commands are clamped into it and the status says
            WORKSPACE_LIMITED.
        closed_contour: whether the contour is closed (rigid objects) or open
            (cables); the Fourier baseline parameterises them differently and the
            image-moments baseline refuses open contours.
        camera, plane_height: the calibrated camera and the height of the object's
            plane, needed by the image-moments baseline only (our method and the
            Fourier baseline are uncalibrated).
        camera_resolution_px: the smallest image motion the sensor shows (px per
            contour point; 0 for an exact projection): repeated frames after a step the
            camera should have seen are a camera that stopped responding, not rest.
        max_sample_error_px: the sensor's bound on the largest sample error at
            termination, when ``config.max_sample_error_px`` is None (.inf: none).

    ``measured_pose`` (the robot's measured pose, as ``pose_command``; optional, and
    unconnected the lag is not known): the termination is met only with the robot within
    ``config.settle_lag`` x the initial amplitudes of its command (``tracking_lag``).
    """
    config.validate()
    spec = servo_method(method)
    if not (np.isfinite(object_length) and object_length > 0):
        raise ValueError(f"object length must be finite and > 0 m, got {object_length}")
    problems = method_problems(config, method, closed_contour)
    if problems:
        raise ValueError("; ".join(problems))
    if spec.feature == "moments":
        if camera is None or plane_height is None:
            raise ValueError("the image-moments baseline needs the calibrated camera and the "
                             "object's plane height (its interaction matrix is analytic)")
    builder = DiagramBuilder()
    if spec.feature == "pca":
        feature = builder.AddNamedSystem("pca_feature", PcaFeature(config))
        num_features = config.num_features
    elif spec.feature == "fourier":
        feature = builder.AddNamedSystem("fourier_feature", FourierFeature(
            config, closed_contour))
        num_features = feature.num_features
    else:
        feature = builder.AddNamedSystem("image_moments_feature", ImageMomentsFeature(
            config, camera, plane_height))
        num_features = 3
    gate = builder.AddNamedSystem("frame_gate", FrameGate(config))
    controller = builder.AddNamedSystem("servo_controller", ServoController(
        config, spec, num_features, object_length, initial_pose, workspace, seed,
        camera_resolution_px, max_sample_error_px))
    builder.ExportInput(controller.get_measured_pose_input_port(), "measured_pose")

    builder.Connect(feature.get_feature_output_port(), controller.get_feature_input_port())
    builder.Connect(feature.get_latest_contour_output_port(),
                    controller.get_latest_contour_input_port())
    builder.Connect(feature.get_contour_valid_output_port(),
                    controller.get_contour_valid_input_port())
    if config.occlusion == "complete":  # a PCA method (method_problems)
        completion = builder.AddNamedSystem("contour_completion", ContourCompletion(config))
        builder.ExportInput(completion.get_contour_input_port(), "contour")
        builder.Connect(completion.get_contour_output_port(), gate.get_contour_input_port())
        builder.Connect(completion.get_visibility_output_port(),
                        gate.get_visibility_input_port())
        builder.Connect(gate.get_visibility_output_port(),
                        controller.get_visibility_input_port())
        for source, sink in ((feature.get_mean_contour_output_port(),
                              completion.get_mean_contour_input_port()),
                             (feature.get_window_basis_output_port(),
                              completion.get_window_basis_input_port()),
                             (feature.get_window_count_output_port(),
                              completion.get_window_count_input_port())):
            builder.Connect(source, sink)
    else:
        builder.ExportInput(gate.get_contour_input_port(), "contour")
    builder.Connect(gate.get_contour_output_port(), feature.get_contour_input_port())
    builder.Connect(gate.get_last_verdict_output_port(),
                    controller.get_frame_verdict_input_port())
    builder.Connect(controller.get_expects_change_output_port(),
                    gate.get_expects_change_input_port())
    target_input = builder.ExportInput(controller.get_target_contour_input_port(),
                                       "target_contour")
    builder.ConnectInput(target_input, gate.get_target_contour_input_port())
    if spec.feature == "pca":
        builder.Connect(feature.get_window_basis_output_port(),
                        controller.get_window_basis_input_port())
        builder.Connect(feature.get_mean_contour_output_port(),
                        controller.get_mean_contour_input_port())
        builder.Connect(feature.get_window_noise_output_port(),
                        controller.get_window_noise_input_port())
        builder.ExportOutput(feature.get_explained_variance_output_port(), "explained_variance")
    else:
        builder.ConnectInput(target_input, feature.get_target_contour_input_port())
        builder.Connect(feature.get_target_feature_output_port(),
                        controller.get_target_feature_input_port())
    if spec.feature == "moments":
        matrix = feature  # analytic, at the commanded (or measured) pose
        if measured_pose_input:
            builder.ExportInput(feature.get_pose_input_port(), "pose")
        else:
            builder.Connect(controller.get_pose_command_output_port(),
                            feature.get_pose_input_port())
    else:
        matrix = builder.AddNamedSystem("interaction_matrix_estimator",
                                        InteractionMatrixEstimator(
            config, spec, num_features, object_length))
        window = (feature.get_projected_window_output_port() if spec.feature == "pca"
                  else feature.get_feature_window_output_port())
        builder.Connect(window, matrix.get_projected_window_input_port())
        builder.Connect(gate.get_contour_output_port(), matrix.get_contour_input_port())
        if measured_pose_input:
            builder.ExportInput(matrix.get_pose_input_port(), "pose")
        else:
            builder.Connect(controller.get_pose_command_output_port(),
                            matrix.get_pose_input_port())
    builder.Connect(matrix.get_interaction_matrix_inverse_output_port(),
                    controller.get_interaction_matrix_inverse_input_port())

    builder.ExportOutput(controller.get_pose_command_output_port(), "pose_command")
    builder.ExportOutput(controller.get_status_output_port(), "status")
    builder.ExportOutput(controller.get_ase_output_port(), "ase")
    builder.ExportOutput(controller.get_max_sample_error_output_port(), "max_sample_error")
    builder.ExportOutput(controller.get_depth_error_output_port(), "depth_error")
    builder.ExportOutput(controller.get_tracking_lag_output_port(), "tracking_lag")
    builder.ExportOutput(feature.get_feature_output_port(), "feature")
    builder.ExportOutput(controller.get_local_target_output_port(), "local_target")
    builder.ExportOutput(matrix.get_interaction_matrix_output_port(), "interaction_matrix")
    builder.ExportOutput(gate.get_counts_output_port(), "frame_counts")
    diagram = builder.Build()
    diagram.set_name("contour_servo")
    return diagram
