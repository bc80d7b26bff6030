# Rigid box (flat plate, 30 x 10 cm) held near one end by the planar gantry,
# seen from 1 m above by a 640x480, 60 deg camera looking straight down
# (the paper's numerical simulation, Sect. 5). The paper's servo parameters (K, M, k, alpha, epsilon, lambda); our default loop
# around them (profile: default; --profile paper for the paper's).
# The base of the other box scenarios.
name: box
method: pca-inverse
robot: !Gantry {}
object: !Box
  length: 0.30
  width: 0.10
  thickness: 0.005
  mass: 0.5
  grasp_point: [-0.12, 0.0]
sensor: !Projected {}
camera:
  width: 640
  height: 480
  horizontal_fov_deg: 60.0
  position: [0.1, 0.0, 1.0]
  target: [0.1, 0.0, 0.0]
servo:
  num_samples: 50
  window_size: 5
  num_features: 3
  gain: 0.01
  local_target_threshold: 0.8
  tikhonov: 0.01
initial_pose: [0.0, 0.0, 0.0]
plant:
  time_step: 0.001
  discrete_contact_approximation: sap
