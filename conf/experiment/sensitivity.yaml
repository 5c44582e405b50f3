# @package _global_
# Which parameters matter: python -m pipeline.run -m +experiment=sensitivity [study=morris]
# One Hydra job per M, each running its whole design (every point x placement x seed) as
# ordinary stored trials; python -m pipeline.report then writes sensitivity.csv and .png.
# Sobol', base 256, 8 factors, 4 seeds: 4,608 points x 3 placements x 4 seeds = 55,296
# trials a job, 110,592 in all.
defaults:
  - /sensitivity: proposed
  - /study: sobol
hydra:
  sweeper:
    params:
      algo: proposed
      M: 3,10
