# The box plate in space (issue 20): held by the KUKA LWR IV arm by its handle, lifted
# 10 cm above the table, moved by the 6-DoF servo (servo.motion_dimension 6: world-frame
# twists, r = position + orientation). The camera looks obliquely (about 40 deg below the
# horizontal, from the side opposite the arm and off both plate axes): seen from straight
# above a tilt of the plate changes its outline only to second order (cos of the tilt)
# and looks like a lift or a shift, so roll and pitch would be all but invisible; seen
# obliquely every tilt foreshortens the outline to first order, and the arm stays behind
# the plate. Window M = 8 > m = 6 and k = 6 features (docs/results.md "Spatial targets":
# the paper's M = 5 leaves the estimate rank-deficient); the projected sensor (--sensor
# rendered for the camera and the contour extractor), the 2-D contour (--contour rgbd for
# the depth at each sample too). The ASE threshold is 0.1 px: on this camera a millimetre
# of plate motion moves the contour by a few hundredths of a pixel of ASE, so the paper's
# 1 px would stop the servo centimetres from the target. The estimator pairs the contours
# with the gripper's measured poses: the arm lags the initial motions (5 deg per axis in
# one frame), and a window of commanded poses misleads the estimate. Both measured in
# docs/results.md "Spatial targets" (the sensitivity and the variants tables).
base: box
name: plate_6dof
robot: !Arm {}
object: !Box
  grasp_point: [-0.23, 0.0]
camera:
  position: [0.75, -0.55, 0.75]
  target: [0.2, 0.0, 0.1]
  up: [0.0, 0.0, 1.0]
estimator_pose: measured
servo:
  motion_dimension: 6
  window_size: 8
  num_features: 6
  ase_threshold: 0.1
# x, y, z (m), roll, pitch, yaw (rad) of the gripper frame: 10 cm above the plate's rest.
initial_pose: [0.0, 0.0, 0.1045, 0.0, 0.0, 0.0]
# dx, dy, dz (m), droll, dpitch, dyaw (rad): lift 3 cm, shift, tilt and turn.
target_offset: [0.03, -0.02, 0.03, 0.15, -0.1, 0.2]
workspace:
  lower: [-0.3, -0.3, 0.03]
  upper: [0.15, 0.3, 0.3]
  max_tilt: 0.6
  yaw_lower: -1.5
  yaw_upper: 1.5
