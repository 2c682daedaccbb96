# uavswarm planning: `python -m uavswarm.plan map=9x9 uavs=3 planner=optimal`.
# Every key is documented once, here or in its config group's file.
defaults:
  - map: 5x5          # conf/map/: 5x5 6x6 7x7 8x8 9x9 (the paper's), or file (map.path=FILE)
  - planner: optimal  # conf/planner/: optimal (exact), greedy, partition, boustrophedon, stc, darp, improve, policy
  - _self_

uavs: 1               # number of UAVs, a positive integer, at most the map's free cells
# What planner=optimal minimises, and what `optimal` and `bound` in plan.json refer to:
# total_actions (the paper's metric), makespan (cycles) or sum_of_lengths (UAVs may stop early).
objective: total_actions
# Seconds for the whole run, every stage of every planner (a positive finite number). optimal
# then returns its best plan and proven bound (its first stage, greedy, always finishes);
# partition and boustrophedon their best complete plan so far; a planner with no complete plan
# yet stops with an error. Maps: at most 1,000,000 cells, free cells x UAVs at most 10,000,000,
# no more UAVs than free cells; optimal also refuses a map whose smallest CP-SAT model passes
# 1,000,000 Booleans (about 1,400 free cells on an open map).
time_limit: 600

hydra:
  job:
    chdir: false
  callbacks:
    # a failed job into a folder holding a run puts that run's .hydra/ record back
    keep_record:
      _target_: uavswarm.cli.KeepEarlierRecord
  run:
    dir: outputs/plan/${map.name}_${uavs}uav_${planner.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/plan-multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${map.name}_${uavs}uav_${planner.name}_${objective}
