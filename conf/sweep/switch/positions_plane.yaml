# @package _global_
# The ablation (conf/sweep/ablation.yaml): the authors' code with switch 5: the current positions only, instead of a trail OR-ed over the cycle.
fidelity:
  positions_plane: current
