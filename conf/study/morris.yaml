# @package sensitivity
# Morris elementary effects (mu*, sigma): a cheap screening, base_samples trajectories.
method: morris
base_samples: 64
