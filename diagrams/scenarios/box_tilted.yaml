# The box of `box`, seen through the rendered camera (RgbdSensor + contour
# extraction) that is neither above the workspace nor aligned with the table axes:
# tilted about 40 deg and rolled. The servo is uncalibrated: nothing changes but
# the gain. alpha = 0.1 instead of the paper's 0.01: with alpha = 0.01 each
# iteration moves the contour by ~0.2 px, below the extraction noise (~0.35 px), the
# window carries no information and the servo stalls (docs/vision.md "Noise and the gain").
base: box
name: box_tilted
sensor: !Rendered {}
camera:
  position: [0.6, -0.5, 0.9]
  target: [0.05, 0.0, 0.0]
  up: [0.5, 1.0, 0.0]
servo:
  gain: 0.1
