# The rigid box of `box`, held by the KUKA LWR IV arm (base 55 cm behind the
# workspace centre) under planar end-effector control.
name: box_lwr
robot: lwr
object_kind: rigid
object:
  shape: box
  length: 0.30
  width: 0.10
  grasp_point: [-0.12, 0.0]
arm:
  model: lwr4
  base_position: [-0.55, 0.0, 0.0]
initial_pose: [0.0, 0.0, 0.0]
workspace:
  lower: [-0.3, -0.3, -1.5]
  upper: [0.15, 0.3, 1.5]
