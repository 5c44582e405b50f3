# @package _global_
# The paper's reading, as we implement it (every default): synchronous updates, r' = 100,
# FAT aiming at the farthest sheep in range, our three placements.
