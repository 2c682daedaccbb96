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
# The training budget of each case, <map>_<n>uav_<mode>: cycles (model.frames), environments per
# seed (model.envs_per_seed) and, where they were measured better, a longer exploration schedule
# (model.epsilon_fraction, model.epsilon_end) and a lighter imitation loss (model.imitation).
# Cases not listed, and keys a case does not give, use the model's defaults (3,000 cycles, 16
# environments, epsilon 0.5 -> 0.2 over half the budget, imitation 1). The larger maps need more
# search; each budget is sized to train in under 10 minutes with two jobs at a time on the 2-core
# machine (README, "Beyond the paper").
budget:
  8x8_1uav_local: {frames: 6000, envs_per_seed: 16}
  8x8_2uav_local: {frames: 6000, envs_per_seed: 48}
  8x8_2uav_global: {frames: 6000, envs_per_seed: 16}
  8x8_3uav_local: {frames: 3500, envs_per_seed: 48, epsilon_fraction: 1.0, epsilon_end: 0.3}
  8x8_3uav_global: {frames: 8000, envs_per_seed: 48}
  9x9_1uav_local: {frames: 8000, envs_per_seed: 48}
  9x9_2uav_local: {frames: 4500, envs_per_seed: 48, epsilon_fraction: 1.0, epsilon_end: 0.3}
  9x9_2uav_global: {frames: 8000, envs_per_seed: 48, epsilon_fraction: 1.0, epsilon_end: 0.3, imitation: 0.25}
  9x9_3uav_local: {frames: 3000, envs_per_seed: 48, epsilon_fraction: 1.0, epsilon_end: 0.3}
  9x9_3uav_global: {frames: 6000, envs_per_seed: 48}
model:
  frames: ${oc.select:budget.${map.name}_${uavs}uav_${mode.name}.frames,${dqn_default:frames}}
  envs_per_seed: ${oc.select:budget.${map.name}_${uavs}uav_${mode.name}.envs_per_seed,${dqn_default:envs_per_seed}}
  epsilon_fraction: ${oc.select:budget.${map.name}_${uavs}uav_${mode.name}.epsilon_fraction,${dqn_default:epsilon_fraction}}
  epsilon_end: ${oc.select:budget.${map.name}_${uavs}uav_${mode.name}.epsilon_end,${dqn_default:epsilon_end}}
  imitation: ${oc.select:budget.${map.name}_${uavs}uav_${mode.name}.imitation,${dqn_default:imitation}}
hydra:
  sweep:
    dir: outputs/dqn
  sweeper:
    params:
      map: 5x5,6x6,7x7,8x8,9x9
      +sweep/swarm: baseline,2uav_local,2uav_global,3uav_local,3uav_global
