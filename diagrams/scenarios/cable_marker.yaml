# The default `cable` scene through the paper's full perception chain on the arm: an
# L-shaped tool puts the gripper 12 cm from the flange axis, so the camera above sees
# the gripper's green marker; the rendered camera, the cable extractor and the
# gripper end from the detected marker. alpha 0.1 (docs/vision.md "Noise and the gain").
base: cable
name: cable_marker
sensor: !Rendered
  tracking: marker
robot: !Arm
  base_position: [-0.67, 0.0, 0.0]  # 12 cm further back: the wrist sits where it would with a straight tool
  tool_reach: -0.12
servo:
  gain: 0.1
