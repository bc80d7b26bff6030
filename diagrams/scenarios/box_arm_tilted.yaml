# `box_arm` seen by a camera tilted about 40 deg and rolled: the rigid box held by
# the KUKA LWR IV arm by a handle 8 cm beyond its end, the rendered camera and the
# contour extractor, alpha 0.1 (see docs/vision.md "Noise and the gain"). The servo is
# uncalibrated: only the camera pose differs from `box_arm`.
base: box_arm
name: box_arm_tilted
camera:
  position: [0.6, -0.5, 0.9]
  target: [0.05, 0.0, 0.0]
  up: [0.5, 1.0, 0.0]
