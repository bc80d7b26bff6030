# plate_6dof behind a bar (issue 27): half a second after the initial motions a grey bar
# (60 cm long, 4 x 4 cm) comes in between the camera and the plate and stays over the
# plate's handle end, hiding about a third of its outline at the default target. The servo
# completes the hidden samples from its PCA window and takes the ASE on the seen ones
# (servo.occlusion complete; the paper's loop, hold, has no contour while any sample is
# hidden and ends lost); the RGB-D contour. The projected sensor knows which samples the
# bar hides; --sensor rendered with --set sensor.occlusions=depth finds them in the depth
# image, best with the sharp sensing (--set camera.supersampling=2 --set
# sensor.edges=subpixel --set sensor.depth=inward: 19 of 20 targets behind the bar, one
# of them converged 10.7 mm off) and a threshold it resolves (--set
# servo.ase_threshold=0.03: 17 of 20, none off) (docs/vision.md "Occlusions"; measured
# in docs/results.md "Occlusions" and "The ASE threshold and the sensing's floor").
base: plate_6dof
name: plate_6dof_occluded
servo:
  contour: rgbd
  occlusion: complete
occluder:
  size: [0.04, 0.6, 0.04]
  start: [0.9, -0.22, 0.36]
  end: [0.35, -0.22, 0.36]
  start_time: 0.3
  duration: 0.5
