# The default `cable` scene seen by the rendered camera from the front, tilted and
# rolled (not above the workspace, not aligned with the table): the servo is
# uncalibrated, nothing changes but the gain (alpha 0.1: the paper's 0.01 stalls on
# rendered contours, see docs/vision.md "Noise and the gain").
base: cable
name: cable_tilted
sensor: !Rendered {}
camera:
  position: [0.3, -0.7, 0.9]
  target: [-0.15, -0.05, 0.0]
  up: [0.3, 1.0, 0.0]
servo:
  gain: 0.1
