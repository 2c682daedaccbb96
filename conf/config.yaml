# uavswarm training: `python -m uavswarm.train map=8x8 uavs=2 mode=local`.
# Every key is documented once, here or in its config group's file.
defaults:
  - map: 8x8          # conf/map/: 5x5 6x6 7x7 8x8 9x9 (the paper's), or file (map.path=FILE)
  - model: proposed   # conf/model/: proposed (the paper's system) or puente2022 (its contrast system)
  - mode: local       # conf/mode/: local (one network per UAV) or global (one shared network)
  - fidelity: authors # conf/fidelity/: authors (the authors' code) or textbook (every departure undone)
  - _self_

uavs: 2               # number of UAVs, any positive integer
seeds: [0, 1, 2, 3, 4]  # one independent run per seed, all batched in one process
episodes: 30          # training episodes per run of the paper's learner (the paper: 30); model=dqn trains model.frames cycles instead and ignores it
# Flight budget in cycles per episode. The paper's 30-minute limit is wall-clock computation of
# the authors' code (5-14 s per action on a 2-core machine, so a few hundred actions); a budget
# in moves is reproducible. 1000 cycles lets most episodes of the reproduced system complete.
max_cycles: 1000
device: cpu           # cpu, cuda, cuda:1, ...
threads: 1            # torch intra-op threads (1 is fastest on a busy 2-core machine)
progress: true        # progress bar on stderr
# Cycles between checkpoints of the whole run state (checkpoint.pt in the run directory; 0: only
# when stopped by SIGINT or SIGTERM). The same command into the same run directory resumes from
# it, with results identical to an uninterrupted run's; the checkpoint is deleted when the run ends.
checkpoint_every: 500

hydra:
  job:
    chdir: false
  callbacks:
    # a failed job into a folder holding a run puts that run's .hydra/ record back
    keep_record:
      _target_: uavswarm.cli.KeepEarlierRecord
  run:
    # one folder per distinct configuration (config_id: a hash of every key but progress and
    # checkpoint_every): the same command resumes an unfinished run and skips a finished one
    dir: outputs/train/${map.name}_${uavs}uav_${mode.name}_${model.name}/${config_id:}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${map.name}_${uavs}uav_${mode.name}_${model.name}_${config_id:}
