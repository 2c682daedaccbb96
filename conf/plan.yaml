# uavswarm planning: `python -m uavswarm.plan map=9x9 uavs=3 planner=optimal`.
# Every key is documented once, here or in its config group's file.
defaults:
  - map: 5x5          # conf/map/: 5x5 6x6 7x7 8x8 9x9 (the paper's), or file (map.path=FILE)
  - planner: optimal  # conf/planner/: optimal (exact), greedy, partition, boustrophedon
  - _self_

uavs: 1               # number of UAVs, any positive integer
# What planner=optimal minimises, and what `optimal` and `bound` in plan.json refer to:
# total_actions (the paper's metric), makespan (cycles) or sum_of_lengths (UAVs may stop early).
objective: total_actions
time_limit: 600       # seconds planner=optimal may search; then it returns its best plan and proven bound

hydra:
  job:
    chdir: false
  run:
    dir: outputs/plan/${map.name}_${uavs}uav_${planner.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/plan-multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${map.name}_${uavs}uav_${planner.name}_${objective}
