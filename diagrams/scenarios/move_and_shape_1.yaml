# The paper's "move and shape" (Sect. 6, first row): the sponge, held at one end by the
# gantry and otherwise free, starts in free space; a second KUKA LWR IV stands fixed in
# the workspace (joints locked), its straight tool a post on the table 2.5 cm beyond the
# sponge's free end. The target contour is recorded by moving the sponge into the post
# and pressing until it deforms (target_offset); the servo, unchanged, must move, make
# contact and shape the sponge.
base: sponge
name: move_and_shape_1
object: !Sponge
  clamp_point: []
contact_arm:
  model: lwr4
  base_position: [0.75, 0.0, 0.0]
  post_xy: [0.15, 0.0]
camera:
  position: [0.08, 0.0, 0.4]
  target: [0.08, 0.0, 0.0]
target_offset: [0.045, 0.0, 0.0]
