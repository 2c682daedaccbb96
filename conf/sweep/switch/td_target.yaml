# @package _global_
# The ablation (conf/sweep/ablation.yaml): the authors' code with switch 1: r + gamma * max Q(s'), 0 at terminal, instead of gamma * argmax index.
fidelity:
  td_target: max_value
