# @package _global_
# A swarm of the paper's grid (conf/sweep/paper.yaml). 3 UAVs, one network per UAV.
defaults:
  - override /mode: local
uavs: 3
