# The contrast system of Puente et al. 2022 (docs/reproduction.md); keys as in proposed.yaml.
name: puente2022
kind: paper               # the learner: a package of uavswarm/algorithms/ (paper: the authors' learner; dqn)
hidden: [167]
hidden_activation: linear
optimizer: rmsprop
lr: 0.001
rmsprop_rho: 0.9
rmsprop_eps: 1.0e-07
gamma: 0.902865796260127
memory_size: 60
batch_size: 63
epochs: 2
rewards:
  new_cell: 358.736076826821
  revisit: -31.1376955791041
  invalid: -225.171111437135
exploration:
  epsilon: 0.468937067929711
  decay: 0.929049010143763
  floor: 0.05
