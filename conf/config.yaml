# One Hydra job = one algorithm x one M x one set of model values, over every chosen
# placement and seeds seed_offset .. seed_offset + n_seeds - 1.
defaults:
  - algo: proposed
  - pattern: all
  - executor: local
  - sheep: paper
  - shepherd: paper
  - world: paper
  - replication: fixed
  - _self_
  - reading: paper

M: 5
n_seeds: 100
# FAT's and FAT-OCC's target (only they read these; conf/reading/ has the harness's): aim
# target_offset behind the chosen sheep, chosen among the sheep in range (in_range, Eq. 3)
# or among all sheep (all).
algo:
  target_offset: 0.0
  target_scope: in_range
# Robustness studies (ours; the paper's model at these values): faults.count shepherds,
# drawn from the seed, fail at step faults.step (freeze: stand still but still repel and
# are seen; remove: leave the world). only_below_M: a sweep's jobs with count >= M are
# skipped with a note instead of refused. noise.sigma: std. dev. per coordinate of
# the error in every position a shepherd observes.
faults:
  count: 0
  step: 100
  mode: freeze
  only_below_M: false
noise:
  sigma: 0.0
seed_offset: 0
results_dir: results
force: false
# Start-up guards (pipeline/budget.py): a sweep of more than budget.trial_steps (trials x
# world.max_steps, a step of N sheep and M shepherds counting ((N + M) / 55)^2, so the
# paper's flock at M = 5 counts 1; 1e9 is about 8 CPU-hours) runs only with confirm=true.
# A sweep whose largest trial does not fit in memory is refused.
budget:
  trial_steps: 1.0e9
confirm: false

# Hydra's own records (each job's config, overrides and log) go to the user's cache dir
# ($XDG_CACHE_HOME or ~/.cache, else the temp dir)/shepherding-hydra, never into the
# store, so a read-only store stays usable; set hydra.run.dir / hydra.sweep.dir to move them.
hydra:
  run:
    dir: ${hydra_records:}/run/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${hydra_records:}/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  job_logging:
    root:
      level: WARNING
