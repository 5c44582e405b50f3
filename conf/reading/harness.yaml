# @package _global_
# All of the first author's harness's choices together: sequential updates, r' = 60, FAT
# aiming 2 behind the farthest of all sheep, and its ring placements (see the single ones).
defaults:
  - sequential
  - r60
  - fat_offset
  - rings
