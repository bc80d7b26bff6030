# "Move and shape" in space (issue 26): the sponge of sponge_6dof, free but for the arm's
# grip (no clamp), pressed from above by the tool of a second, locked arm: the tool points
# down, its end 1.5 cm above the sponge's far end at the start. The target contour is
# recorded after lifting the sponge 3 cm into it (the tool dents its far end and bends it
# down); the servo starts in free space.
base: sponge_6dof
name: move_and_shape_3d
object: !Sponge
  clamp_point: []
contact_arm:
  model: lwr4
  base_position: [0.75, 0.0, 0.0]
  post_xy: [0.08, 0.0]
  post_gap: 0.145
target_offset: [0.0, 0.0, 0.03, 0.0, 0.0, 0.0]
