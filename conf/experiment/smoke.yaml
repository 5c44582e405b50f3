# @package _global_
# A few seconds, end to end: python -m pipeline.run -m +experiment=smoke
n_seeds: 2
world:
  max_steps: 300
hydra:
  sweeper:
    params:
      algo: proposed,fat
      M: 1,3
