# @package _global_
# The DQN on the paper's 15 cases, both modes, as one multirun (`make dqn-table`):
#   python -m uavswarm.train -m +sweep=dqn [hydra/launcher=joblib] [key=value ...]
# 5 maps x 5 swarms (1 UAV, 2 and 3 UAVs with local and with global networks) = 25 jobs, each
# training 5 seeds in one process; one UAV runs once (local and global coincide). Jobs land in
# ${hydra.sweep.dir}/<map>_<n>uav_<mode>_dqn; a rerun skips every job whose results.json exists.
defaults:
  - override /model: dqn
seeds: [0, 1, 2, 3, 4]
threads: 1          # one torch thread per job: the launcher runs one job per core
progress: false
hydra:
  sweep:
    dir: outputs/dqn
  sweeper:
    params:
      map: 5x5,6x6,7x7,8x8,9x9
      +sweep/swarm: baseline,2uav_local,2uav_global,3uav_local,3uav_global
