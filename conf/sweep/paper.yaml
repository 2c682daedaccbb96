# @package _global_
# The paper's experiment grid as one multirun (`make paper`):
#   python -m uavswarm.train -m +sweep=paper [hydra/launcher=joblib] [key=value ...]
# 5 maps x 2 models x 5 swarms (1 UAV, 2 and 3 UAVs with local and with global networks) = 50 jobs,
# each training 5 seeds in one process. One UAV runs once per model: local and global coincide.
# Jobs land in ${hydra.sweep.dir}/<map>_<n>uav_<mode>_<model>; a rerun skips every job whose
# results.json exists, so an interrupted sweep resumes where it stopped. A command-line value
# replaces the list below (`map=5x5` runs that map's 10 jobs). Report: python -m uavswarm.report DIR
seeds: [0, 1, 2, 3, 4]
episodes: 30
max_cycles: 1000
threads: 1          # one torch thread per job: the launcher runs one job per core
progress: false     # parallel jobs would interleave their progress bars
hydra:
  sweep:
    dir: outputs/paper
  sweeper:
    params:
      map: 5x5,6x6,7x7,8x8,9x9
      model: proposed,puente2022
      +sweep/swarm: baseline,2uav_local,2uav_global,3uav_local,3uav_global
