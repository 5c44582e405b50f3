# @package _global_
# The harness's placements: a hollow half ring (radii 40 to 60 by area) around (-50, -50)
# for bottom-left and around its mirror (50, 50) for top-right (world.ring_*). The harness
# has no surrounding placement (without a direction its ring is a full ring around the
# same base point, which with radii 40 to 60 cannot surround a flock of radius 80), so our
# surrounding stays.
pattern:
  names: [ring_bottom_left, ring_top_right, surrounding]
