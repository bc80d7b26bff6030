# The `sponge` cell with the KUKA LWR IV and the rendered camera: the arm holds the
# sponge by a handle from 8 cm beyond its end, the jaws on its end face, so that the
# wrist does not hide the sponge from the camera 0.4 m above (held at its end like the
# gantry, the wrist covered most of it: measured, the servo then shaped the visible
# part, 0.42 rad off). alpha 0.1 for the rendered camera (docs/vision.md "Noise and the gain").
base: sponge
name: sponge_arm
robot: !Arm {}
sensor: !Rendered {}
object: !Sponge
  grasp_point: [-0.14, 0.0]
  jaws_point: [-0.052, 0.0]
  grasp_length: 0.02
servo:
  gain: 0.1
