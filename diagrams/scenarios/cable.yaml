# The default scenario: a 50 cm cable lying on the table, left tip clamped on the
# far side of the workspace, right tip held by the KUKA LWR IV arm (paper Sect. 5-6),
# seen from 1 m above by a 640x480, 60 deg camera. The cable lies beyond the gripper,
# so the arm does not pass between the camera and the cable. The paper's servo
# parameters, our default loop around them (--profile paper for the paper's).
# The base of the other cable scenarios.
name: cable
method: pca-inverse
robot: !Arm
  model: lwr4
  base_position: [-0.55, 0.0, 0.0]
object: !Cable
  length: 0.5
  radius: 0.006
  num_segments: 20
  bending_stiffness: 0.05
  left_tip: [0.25, -0.25, 1.22]
  initial_curvature: 4.0
  grasp_yaw: 3.141592653589793
sensor: !Projected {}
# The README's run: turn the held tip by 0.5 rad and move it 5 cm (the arm converges on
# it with every sample within the projected sensor's 2 px: docs/results.md).
target_offset: [-0.04, -0.03, 0.5]
camera:
  position: [0.1, -0.05, 1.0]
  target: [0.1, -0.05, 0.0]
