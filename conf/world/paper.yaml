# Goal disc, psi's floor radius, the step limit, and our placement geometry.
goal: [50.0, 50.0]
goal_radius: 20.0
r_floor: 3.0
max_steps: 3000
placement_distance: 100.0
placement_spread: 15.0
ring_jitter: 4.5
# synchronous (the paper's equations) or sequential (the first author's harness: sheep,
# then shepherds, move one at a time in index order, each seeing the world at its turn).
update: synchronous
# The harness's hollow ring (pattern=ring_bottom_left / ring_top_right): radius uniform by
# area in [ring_inner, ring_outer] around the base point (ring_base_x, ring_base_y) for
# bottom_left, its mirror through the flock's centre for top_right. The harness's default
# base (-50, -50) in its coordinates, which are ours (flock disc r 80 at the origin, goal
# (50, 50) r 20).
ring_base_x: -50.0
ring_base_y: -50.0
ring_inner: 40.0
ring_outer: 60.0
