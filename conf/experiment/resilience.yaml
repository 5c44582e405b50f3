# @package _global_
# Shepherd failure: python -m pipeline.run -m +experiment=resilience
# k = 0..M-1 of the M shepherds fail at step 100, frozen or removed. The sweep is a
# cartesian product, so k runs over 0..9 for both M and the jobs with k >= M (M = 5,
# k = 5..9) are skipped with a note (faults.only_below_M). k = 0 is the plain model
# whatever the mode, so its remove jobs find the freeze jobs' trials stored.
# 100 seeds x 3 placements: 18,000 trials, 16,800 of them distinct (the k = 0
# remove jobs find the freeze jobs' trials stored): 107 s on 2 cores (measured).
n_seeds: 100
faults:
  step: 100
  only_below_M: true
hydra:
  sweeper:
    params:
      algo: proposed,fat
      M: 5,10
      faults.mode: freeze,remove
      faults.count: range(0,10)
