# Beyond the paper: a DQN that learns short coverage paths (uavswarm/dqn.py). It is textbook by
# construction (TD target with the max and the terminal case, a linear head, true next states, no
# observation quirks), so the fidelity switches, which describe the authors' code, do not apply.
name: dqn
kind: dqn
hidden: [256, 256]        # hidden layer widths, then a linear Q head
hidden_activation: relu
lr: 5.0e-04               # Adam learning rate
gamma: 0.98               # discount
double: true              # Double DQN (the online network picks the next action, the target network values it)
loss: smooth_l1           # smooth_l1 (Huber) or l2
tau: 0.01                 # soft target-network update per gradient step (TorchRL SoftUpdate)
buffer_size: 50000        # replay memory per seed (global) or per seed and UAV (local), FIFO
batch_size: 128           # transitions sampled per memory and gradient step
learning_starts: 500      # transitions in a memory before updates start
updates_per_cycle: 1      # gradient steps per environment cycle
grad_clip: 10.0           # gradient-norm clip, per network
frames: 20000             # training budget: environment cycles per seed
epsilon_start: 1.0        # epsilon anneals linearly from start ...
epsilon_end: 0.02         # ... to end ...
epsilon_fraction: 0.5     # ... over this fraction of the budget
masked: true              # mask invalid moves when acting, exploring and in the target's max
own_position_plane: true  # a 4th observation plane marks the observing UAV (a shared network tells UAVs apart)
reward: coverage          # coverage: -step_cost per action, +coverage_bonus per newly covered cell; or paper
step_cost: 1.0
coverage_bonus: 1.0
eval_every: 250           # cycles between greedy evaluations (the best greedy policy is kept)
rewards:                  # the paper's reward constants, used with reward=paper
  new_cell: 29.40
  revisit: -31.66
  invalid: -45.44
