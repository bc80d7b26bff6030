# The paper's full perception chain on the arm: the box of `box_arm` (held by a handle
# 8 cm beyond its end, so that neither the tool's finger nor the marker covers the
# plate) by the KUKA LWR IV with an L-shaped tool whose finger puts the gripper 12 cm
# from the flange axis, so the wrist hides neither the plate nor the green marker
# over the grasp point; the rendered camera 1 m above, the contour extractor, and the
# end-effector's pixel from the detected marker. alpha 0.1 (docs/vision.md "Noise and the gain").
base: box_arm
name: box_marker
sensor: !Rendered
  tracking: marker
robot: !Arm
  base_position: [-0.67, 0.0, 0.0]  # 12 cm further back: the wrist sits where it would with a straight tool
  tool_reach: -0.12
