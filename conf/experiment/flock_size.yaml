# @package _global_
# Flock size: python -m pipeline.run -m +experiment=flock_size
# N sheep on the same disc of radius 80 (a larger flock is a denser one).
# 100 seeds x 3 placements: 4,800 trials, about 1 minute on 2 cores (measured:
# 47 s with the 1,200 N = 50 trials already stored by +experiment=resilience).
n_seeds: 100
hydra:
  sweeper:
    params:
      algo: proposed,fat
      M: 5,10
      sheep.N: 25,50,100,200
