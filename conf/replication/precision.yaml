# Seeds chosen per cell (algo x placement x M x parameters) for a target precision, by
# Stein's two-stage procedure: a pilot of `pilot` seeds, then as many as its variance
# needs for the half-widths below (success: absolute, on the success rate; time: relative,
# on the restricted mean time to success), at most max_seeds. n_seeds is not read. Seeds
# stay consecutive from seed_offset, so every trial is an ordinary cached trial.
name: precision
pilot: 20
halfwidth:
  success: 0.03
  time: 0.05
max_seeds: 1000
