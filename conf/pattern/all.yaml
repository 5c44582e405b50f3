# All three starting placements of Section 4.1.
names: [bottom_left, top_right, surrounding]
