# Shape servoing of a deformable sponge (Drake FEM, paper Sect. 6 "sponge"): a 12 x 8 x
# 3 cm kitchen sponge lying on the table, its far end clamped to the table, the near end
# held by the planar gantry (--robot arm for the arm); moving the gripper bends,
# compresses and shears it. The camera 0.4 m above sees the outline of its top face
# (closed contour). The paper's servo parameters, our default loop around them
# (--profile paper for the paper's). The FEM step is 2 ms (docs/scene.md "The sponge").
name: sponge
method: pca-inverse
robot: !Gantry {}
object: !Sponge
  length: 0.12
  width: 0.08
  thickness: 0.03
  youngs_modulus: 3.0e4
  poissons_ratio: 0.3
  mass_density: 50.0
  cells: [4, 3, 1]  # the coarsest within 0.5 px of the finest (docs/scene.md "The sponge")
  grasp_point: [-0.04, 0.0]
  clamp_point: [0.04, 0.0]
sensor: !Projected {}
camera:
  position: [0.05, 0.0, 0.4]
  target: [0.05, 0.0, 0.0]
initial_pose: [0.0, 0.0, 0.0]
plant:
  time_step: 0.002
  discrete_contact_approximation: sap
