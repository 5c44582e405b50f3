# @package _global_
# The first author's harness's updates: sheep, then shepherds, move one at a time in index
# order, each seeing the world as it stands at its turn (the paper's equations: synchronous).
world:
  update: sequential
