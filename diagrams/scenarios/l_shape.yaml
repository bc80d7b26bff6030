# A non-symmetric rigid object: an L-shaped plate (25 x 20 cm bounding box, 6 cm legs),
# held near the end of its long leg by the planar gantry (--robot arm for the arm).
name: l_shape
robot: !Gantry {}
object: !LPlate
  length: 0.25
  width: 0.20
  leg_width: 0.06
  thickness: 0.005
  mass: 0.6
  grasp_point: [0.09, -0.07]
sensor: !Projected {}
camera:
  position: [0.0, 0.0, 1.0]
  target: [0.0, 0.0, 0.0]
initial_pose: [0.0, 0.0, 0.0]
