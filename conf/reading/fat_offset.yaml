# @package _global_
# The harness's FAT: aim 2 behind the sheep farthest from the goal, at p + 2 phi(p - x_g),
# chosen among all sheep (its range check is commented out). Only fat and fat_occ read these.
algo:
  target_offset: 2.0
  target_scope: all
