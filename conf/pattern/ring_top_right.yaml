# The first author's harness: a hollow half ring (radii world.ring_inner..ring_outer by
# area) around the mirror of (world.ring_base_x, world.ring_base_y) through the flock's
# centre, i.e. (50, 50) by default, the half beyond the goal.
names: [ring_top_right]
