# The paper's "move and shape", second row: the cell of `move_and_shape_1` with the post
# 3 cm to the side of the sponge's axis, and a target that presses the sponge's corner
# into it while turning: contact, then a sheared and bent shape.
base: move_and_shape_1
name: move_and_shape_2
contact_arm:
  post_xy: [0.15, 0.03]
target_offset: [0.04, -0.01, 0.15]
