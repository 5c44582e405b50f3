# @package _global_
# Flock size: python -m pipeline.run -m +experiment=flock_size
# N sheep on the same disc of radius 80 (a larger flock is a denser one), every algorithm
# but ots (ots_strombom is its working variant), M = 5 and 10: 100 seeds x 3 placements,
# 14,400 trials. Small flocks first, so a run stopped early has whole sizes. The kernel
# uses a neighbour grid from N = 100 on; a flock packed into the goal is still ~N^2 / 2
# pairs within r, so N = 1,000 costs 1.2 ms a step over a whole trial and 3.6 ms packed
# (benchmarks/kernel.py).
n_seeds: 100
# Above the default budget.trial_steps (N = 500 and 1,000 weigh (N + M)^2 a step): the
# preset says yes for you; N = 1,000 alone is most of its cost.
confirm: true
hydra:
  sweeper:
    params:
      sheep.N: 25,50,100,200,500,1000
      algo: proposed,fat,fat_occ,ots_strombom
      M: 5,10
