# @package _global_
# The ablation (conf/sweep/ablation.yaml): all nine switches at their textbook value (conf/fidelity/textbook.yaml).
defaults:
  - override /fidelity: textbook
