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
# The training budget, one rule for every case (no per-case entry): a map with more than
# `above` free cells (here 8x8 with 48 and 9x9 with 60) trains for `frames_per_free_cell` cycles
# per free cell (model.frames), with 48 environments per seed, the base epsilon annealed over the
# whole budget to 0.3 and a lighter imitation loss; a smaller map (5x5-7x7: 21-39 free cells)
# keeps the model's defaults (3,000 cycles, 16 environments, epsilon 0.5 -> 0.2 over half the
# budget, imitation 1). The number of UAVs and the mode do not enter it. A value given on the
# command line (model.frames=...) still overrides it (README, "Beyond the paper: a DQN learner").
budget_rule:
  above: 45
  frames_per_free_cell: 125
  large: {envs_per_seed: 48, epsilon_fraction: 1.0, epsilon_end: 0.3, imitation: 0.25}
model:
  frames: ${dqn_budget:frames}
  envs_per_seed: ${dqn_budget:envs_per_seed}
  epsilon_fraction: ${dqn_budget:epsilon_fraction}
  epsilon_end: ${dqn_budget:epsilon_end}
  imitation: ${dqn_budget:imitation}
hydra:
  sweep:
    dir: outputs/dqn
  sweeper:
    params:
      map: 5x5,6x6,7x7,8x8,9x9
      +sweep/swarm: baseline,2uav_local,2uav_global,3uav_local,3uav_global
