# @package _global_
# Noisy sensing: python -m pipeline.run -m +experiment=noise
# Every position a shepherd observes carries N(0, sigma^2) error per coordinate
# (sigma = 0: the plain model, the same trials as +experiment=paper's).
# 100 seeds x 3 placements: 6,000 trials, about 1.5 minutes on 2 cores (measured:
# 77 s with the 1,200 sigma = 0 trials already stored by +experiment=resilience).
n_seeds: 100
hydra:
  sweeper:
    params:
      algo: proposed,fat
      M: 5,10
      noise.sigma: 0,1,2,5,10
