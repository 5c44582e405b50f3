# Goal disc, psi's floor radius, the step limit, and our placement geometry.
goal: [50.0, 50.0]
goal_radius: 20.0
r_floor: 3.0
max_steps: 3000
placement_distance: 100.0
placement_spread: 15.0
ring_jitter: 4.5
