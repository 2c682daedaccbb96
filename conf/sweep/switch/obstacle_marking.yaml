# @package _global_
# The ablation (conf/sweep/ablation.yaml): the authors' code with switch 4: obstacles never shown visited.
fidelity:
  obstacle_marking: never
