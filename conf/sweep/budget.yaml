# @package _global_
# The flight-budget experiment of docs/reproduction.md (`make budget`): the paper's grid on 5x5 and
# 6x6 with shorter budgets, 100, 200 and 400 cycles per episode (the 1000-cycle runs are the paper
# sweep's own). 2 maps x 3 budgets x 10 configurations = 60 jobs, each 5 seeds x 30 episodes.
#   python -m uavswarm.train -m +sweep=budget hydra/launcher=joblib
#   python -m uavswarm.budget outputs/budget outputs/paper
# It resumes like the paper sweep: a rerun skips every job whose results.json exists.
defaults:
  - paper
  - _self_
hydra:
  sweep:
    dir: outputs/budget
  sweeper:
    params:
      map: 5x5,6x6        # the paper sweep's other keys stay; max_cycles is added to them
      max_cycles: 100,200,400
