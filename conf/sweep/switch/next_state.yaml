# @package _global_
# The ablation (conf/sweep/ablation.yaml): the authors' code with switch 9: the stored next state is the state after the cycle.
fidelity:
  next_state: after_cycle
