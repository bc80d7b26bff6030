# The cable in space (issue 26): a 50 cm cable, its far end clamped on a post 15 cm above
# the table, its near end held by the KUKA LWR IV arm and moved by the 6-DoF servo
# (servo.motion_dimension 6) - lifted, tilted and turned, the cable bends about both
# normals of its tangent, twists, and sags under its weight (50 g/m). It starts on the
# planar cable's arc, raised to the clamp's height. The camera looks obliquely (as for
# plate_6dof: seen from straight above, a lift of the cable changes its image only through
# the perspective), from the side opposite the arm. The contour is the centre line (open,
# K = 50), window M = 8 > m = 6 and k = 6 features, the estimator pairs the contours with
# the measured poses, as plate_6dof's.
base: cable
name: cable_3d
object: !Cable3d
  length: 0.5
  clamp: [0.25, -0.25, 0.15, 0.0, 0.0, 1.22]
  initial_curvature: 4.0
  grasp_yaw: 3.141592653589793
camera:
  position: [0.7, -0.75, 0.7]
  target: [0.1, -0.05, 0.12]
  up: [0.0, 0.0, 1.0]
estimator_pose: measured
servo:
  motion_dimension: 6
  window_size: 8
  num_features: 6
# dx, dy, dz (m), droll, dpitch, dyaw (rad) of the gripper: lift 3 cm, shift, tilt, turn.
target_offset: [-0.03, -0.02, 0.03, 0.1, -0.15, 0.3]
workspace:
  lower: [-0.3, -0.3, 0.03]
  upper: [0.15, 0.3, 0.3]
  max_tilt: 0.8
  yaw_lower: -1.5
  yaw_upper: 1.5
