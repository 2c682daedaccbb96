# @package _global_
# The ablation (conf/sweep/ablation.yaml): the authors' code with switch 6: the global network kept across episodes.
fidelity:
  global_net_reset: never
