# The first author's harness: a hollow half ring (radii world.ring_inner..ring_outer by
# area) around (world.ring_base_x, world.ring_base_y), the half facing away from the goal.
names: [ring_bottom_left]
