# The paper's proposed system (docs/reproduction.md, "The learner").
name: proposed
kind: paper               # the learner: a package of uavswarm/algorithms/ (paper: the authors' learner; dqn)
hidden: [1013]            # hidden layer widths: Dense(1013, relu) -> Dense(4)
hidden_activation: relu   # relu, linear or tanh
optimizer: sgd            # sgd (Keras SGD: no momentum) or rmsprop
lr: 0.01                  # learning rate (Keras default for SGD)
rmsprop_rho: 0.9          # RMSprop decay (Keras default; used only with rmsprop)
rmsprop_eps: 1.0e-07      # RMSprop epsilon, outside the square root (Keras default)
gamma: 0.83               # discount
memory_size: 60           # replay memory: the last 60 transitions, FIFO, never cleared
batch_size: 63            # Keras batch size; >= memory_size, so each epoch is one full-batch step
epochs: 2                 # gradient steps per update (Keras epochs)
rewards:
  new_cell: 29.40         # times (1 + max(rows, cols) / U) for a cell not visited in the snapshot
  revisit: -31.66         # minus c / (rows * cols), c = that UAV's revisit count
  invalid: -45.44         # off the map or into an obstacle
exploration:
  epsilon: 0.49           # initial epsilon; random actions are uniform over the 4 actions
  decay: 0.93             # epsilon factor after every episode
  floor: 0.05             # epsilon lower bound
