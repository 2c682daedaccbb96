# @package _global_
# The ablation (conf/sweep/ablation.yaml): the authors' code with switch 8: one collective memory for the global network (the paper's text).
fidelity:
  global_memory: collective
