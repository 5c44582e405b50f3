# @package _global_
# The paper's study: python -m pipeline.run -m +experiment=paper
n_seeds: 100
hydra:
  sweeper:
    params:
      algo: proposed,fat,fat_occ,ots,ots_strombom
      M: range(1,11)
