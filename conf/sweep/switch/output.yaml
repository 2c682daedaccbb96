# @package _global_
# The ablation (conf/sweep/ablation.yaml): the authors' code with switch 2: a linear output layer instead of softmax.
fidelity:
  output: linear
