# @package _global_
# The alignment term with sign +1 (sheep align with their neighbours' last moves) in place
# of the -1 the paper prints (the harness has -1 too, so this reading is not one of its).
sheep:
  alignment_sign: 1
