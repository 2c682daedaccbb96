# @package _global_
# The paper's grid with a small budget (`make paper-quick`): the same 50 jobs and code paths in
# under 15 minutes on 2 cores. Its numbers are not the paper's: few seeds, episodes and moves.
#   python -m uavswarm.train -m +sweep=paper_quick hydra/launcher=joblib
defaults:
  - paper
  - _self_
seeds: [0, 1, 2]      # 3 seeds: the fewest Shapiro-Wilk accepts
episodes: 4
max_cycles: 200
hydra:
  sweep:
    dir: outputs/paper-quick
