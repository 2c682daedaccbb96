# @package _global_
# The ablation (conf/sweep/ablation.yaml): the authors' code with switch 7: a 4th plane marks the observing UAV.
fidelity:
  uav_identity: own_plane
