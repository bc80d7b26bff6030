# The sponge in space (issue 26): the FEM sponge of sponge_arm held by the arm by its
# handle, lifted 10 cm above the table, its far end clamped on a post; the 6-DoF servo
# (servo.motion_dimension 6) lifts, tilts and twists it, bending it about both axes and
# twisting it. The camera looks obliquely (as for plate_6dof: from straight above a tilt
# changes the outline only to second order), from the side opposite the arm. The contour
# is the outline of the deformed top face (projected; --sensor rendered: its silhouette),
# window M = 8 > m = 6, k = 6 features, the estimator pairs the contours with the
# measured poses, as plate_6dof's.
base: sponge_arm
name: sponge_6dof
sensor: !Projected {}
camera:
  position: [0.4, -0.35, 0.45]
  target: [0.02, 0.0, 0.1]
  up: [0.0, 0.0, 1.0]
estimator_pose: measured
servo:
  gain: 0.01
  motion_dimension: 6
  window_size: 8
  num_features: 6
# x, y, z (m), roll, pitch, yaw (rad) of the gripper frame: the sponge 10 cm above its rest.
initial_pose: [-0.1, 0.0, 0.1152, 0.0, 0.0, 0.0]
# dx, dy, dz (m), droll, dpitch, dyaw (rad): lift 1.5 cm, shift, tilt and twist.
target_offset: [0.0, 0.01, 0.015, 0.15, -0.1, 0.12]
workspace:
  lower: [-0.3, -0.3, 0.03]
  upper: [0.15, 0.3, 0.3]
  max_tilt: 0.6
  yaw_lower: -1.0
  yaw_upper: 1.0
