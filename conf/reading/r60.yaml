# @package _global_
# The harness's shepherd range: shepherds recognise within 60 (the paper states r' = 100).
shepherd:
  r_shepherd: 60.0
