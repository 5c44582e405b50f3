# @package _global_
# Readings study (issue 17): python -m pipeline.run -m +experiment=readings
# Do the paper's conclusions survive its ambiguities? proposed, fat, fat_occ and
# ots_strombom at M = 1, 3, 5, 10 over three placements x 100 seeds, under each reading
# changed alone (conf/reading/<name>.yaml): paper (all defaults: every trial is that of
# +experiment=paper), alignment (sign +1), sequential (the harness's in-turn updates),
# r60 (the harness's r' = 60), fat_offset (the harness's FAT: 2 behind the farthest of all
# sheep; proposed and ots_strombom do not read it, so theirs are the paper's trials),
# rings (the harness's half-ring placements, with our surrounding), and harness (all of
# its choices together). 7 readings x 4 algorithms x 4 M x 300 trials = 33,600 trials, of
# which 7,200 (paper, fat_offset's proposed/ots_strombom) and rings' surrounding ones are
# the paper's, reused from the store. Each job's line names its reading.
n_seeds: 100
hydra:
  sweeper:
    params:
      reading: paper,alignment,sequential,r60,fat_offset,rings,harness
      algo: proposed,fat,fat_occ,ots_strombom
      M: 1,3,5,10
