# The box of `box`, seen by a camera that is neither above the workspace nor
# aligned with the table axes: tilted about 40 deg and rolled (uncalibrated servo).
name: box_tilted
robot: gantry
object_kind: rigid
object:
  shape: box
  length: 0.30
  width: 0.10
  thickness: 0.005
  grasp_point: [-0.12, 0.0]
camera:
  position: [0.6, -0.5, 0.9]
  target: [0.05, 0.0, 0.0]
  up: [0.5, 1.0, 0.0]
initial_pose: [0.0, 0.0, 0.0]
