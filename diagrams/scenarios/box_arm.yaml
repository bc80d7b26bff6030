# Rigid box (30 x 10 cm plate) held by the KUKA LWR IV arm by a handle 8 cm beyond
# its end, so that the arm does not hide the plate from the camera 1 m above; the
# rendered camera and the contour extractor (paper Sect. 6), alpha 0.1 (see docs/vision.md
# "Noise and the gain": the paper's 0.01 stalls on rendered contours).
base: box
name: box_arm
robot: !Arm {}
sensor: !Rendered {}
object: !Box
  grasp_point: [-0.23, 0.0]
servo:
  gain: 0.1
