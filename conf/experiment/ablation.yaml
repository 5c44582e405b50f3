# @package _global_
# The paper's two new terms, switched off and scaled: python -m pipeline.run -m +experiment=ablation
n_seeds: 100
hydra:
  sweeper:
    params:
      algo: proposed
      M: 5
      algo.alpha: 0,0.5,1,2
      shepherd.d4: 0,1,2,4
