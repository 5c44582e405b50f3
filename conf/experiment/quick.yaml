# @package _global_
# The README's first command: every algorithm, three placements, a few M, 10 seeds.
n_seeds: 10
hydra:
  sweeper:
    params:
      algo: proposed,fat,fat_occ,ots,ots_strombom
      M: 1,3,5,10
