# @package _global_
# The README's first command: every algorithm, three placements, a few M, 20 seeds (1,200 trials).
n_seeds: 20
hydra:
  sweeper:
    params:
      algo: proposed,fat,fat_occ,ots,ots_strombom
      M: 1,3,5,10
