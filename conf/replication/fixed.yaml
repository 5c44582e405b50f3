# The paper's design: n_seeds seeds per cell, seed_offset .. seed_offset + n_seeds - 1.
name: fixed
