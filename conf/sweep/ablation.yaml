# @package _global_
# The ablation of docs/reproduction.md (`make ablation`): the authors' code with one of its nine
# departures from textbook Q-learning undone at a time, and with all nine undone (`textbook`), on
# 5x5 and 6x6 with 2 UAVs sharing one global network (the swarm every switch acts on), the proposed
# system, the paper's protocol. 2 maps x 10 = 20 jobs; the authors' code itself is the paper sweep's run.
#   python -m uavswarm.train -m +sweep=ablation hydra/launcher=joblib
#   python -m uavswarm.ablation outputs/ablation outputs/paper
# It resumes like the paper sweep: a rerun skips every job whose results.json exists.
defaults:
  - paper
  - _self_
hydra:
  sweep:
    dir: outputs/ablation
  sweeper:
    params:
      map: 5x5,6x6
      model: proposed
      +sweep/swarm: 2uav_global
      +sweep/switch: td_target,output,train_map_plane,obstacle_marking,positions_plane,global_net_reset,uav_identity,global_memory,next_state,textbook
