# Global sensitivity analysis of the proposed rule (issue 13): the factors varied together
# and their ranges [low, high] (uniform), named by their model parameter. Every other model
# value is the configured one (conf/sheep, conf/shepherd, conf/world, algo). The design has
# base_samples x (2 x factors + 2) points for Sobol' (second_order: also S2), base_samples x
# (factors + 1) for Morris; every point runs seeds seed_offset .. + seeds_per_point - 1 on
# every placement, so all points see the same flocks (common random numbers).
factors:
  d1: [1.0, 5.0]
  d2: [25.0, 200.0]
  d3: [0.0, 2.0]
  d4: [0.0, 4.0]
  alpha: [0.0, 2.0]
  r_shepherd: [50.0, 150.0]
  c2: [0.0, 1.0]
  c4: [200.0, 800.0]
base_samples: 256
seeds_per_point: 4
design_seed: 0
second_order: true
num_levels: 4
