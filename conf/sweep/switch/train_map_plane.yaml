# @package _global_
# The ablation (conf/sweep/ablation.yaml): the authors' code with switch 3: the map plane in training inputs as when acting, instead of zeros.
fidelity:
  train_map_plane: map
