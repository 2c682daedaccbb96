# @package _global_
# A swarm of the paper's grid (conf/sweep/paper.yaml). 2 UAVs, one network shared by all UAVs.
defaults:
  - override /mode: global
uavs: 2
