# @package _global_
# A swarm of the paper's grid (conf/sweep/paper.yaml). One UAV: local and global networks are the same system (the paper's baseline), run as local.
defaults:
  - override /mode: local
uavs: 1
