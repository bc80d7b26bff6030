# The default scenario: a 50 cm cable lying on the table, left tip clamped, right
# tip held by the KUKA LWR IV arm (paper Sect. 5-6), seen from 1 m above by a
# 640x480, 60 deg camera. Paper defaults for the servo.
name: cable
robot: lwr
object_kind: cable
cable:
  length: 0.5
  radius: 0.006
  num_segments: 20
  bending_stiffness: 0.05
  left_tip: [-0.35, -0.15, -0.7]
  initial_curvature: 4.0
camera:
  position: [-0.1, 0.0, 1.0]
  target: [-0.1, 0.0, 0.0]
arm:
  model: lwr4
  base_position: [-0.55, 0.0, 0.0]
