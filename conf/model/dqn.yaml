# Beyond the paper: a DQN that learns short coverage paths (uavswarm/dqn.py). It is textbook by
# construction (TD target with the max and the terminal case, a linear head, true next states, no
# observation quirks), so the fidelity switches, which describe the authors' code, do not apply.
# The defaults were chosen by measurement (README, "Beyond the paper").
name: dqn
kind: dqn                 # the learner: uavswarm/algorithms/dqn/
# network
hidden: [256, 256]        # hidden layer widths, then a linear Q head
hidden_activation: relu
view: egocentric          # egocentric: planes re-centred on the observing UAV; absolute: as observed
own_position_plane: true  # a 4th observation plane marks the observing UAV
uav_identity: true        # global mode: the shared network also reads the UAV's index (one-hot)
# learning
lr: 5.0e-04               # Adam learning rate
gamma: 0.98               # discount
double: true              # Double DQN (the online network picks the next action, the target network values it)
loss: smooth_l1           # smooth_l1 (Huber) or l2
tau: 0.01                 # soft target-network update per gradient step (TorchRL SoftUpdate)
n_steps: 1                # n-step returns: a transition spans up to n of its UAV's steps
return_bound: true        # raise TD targets to the return that followed (covered episodes only)
imitation: 1.0            # weight of the large-margin loss on each seed's best covering episode (0: off)
margin: 0.8               # its margin (DQfD's value)
buffer_size: 50000        # replay memory per seed (global) or per seed and UAV (local), FIFO
batch_size: 128           # transitions sampled per memory and gradient step
learning_starts: 500      # transitions in every memory before updates start
updates_per_cycle: 1      # gradient steps per environment cycle
grad_clip: 10.0           # gradient-norm clip, per network
# experience
envs_per_seed: 16         # environments per seed, stepped together
frames: 3000              # training budget: environment cycles (of all envs_per_seed at once)
episode_cycles: 0         # cycles of a training episode; 0: 3 x free cells / UAVs
epsilon_start: 0.5        # the base epsilon anneals linearly from start ...
epsilon_end: 0.2          # ... to end ...
epsilon_fraction: 0.5     # ... over this fraction of the budget;
epsilon_spread: 7.0       # environment e of E explores with base ** (1 + spread * e / (E - 1))
masked: true              # mask invalid moves when acting, exploring and in the target's max
explore: frontier         # random moves: uniform over the allowed ones, or frontier: over those into unvisited cells (if any)
eval_every: 250           # cycles between greedy evaluations (the best greedy policy is kept)
# reward
reward: coverage          # coverage: -step_cost per action, +coverage_bonus per newly covered cell; or paper
step_cost: 1.0
coverage_bonus: 1.0
team_reward: true         # every UAV is rewarded with the swarm's summed reward of its cycle
rewards:                  # the paper's reward constants, used with reward=paper
  new_cell: 29.40
  revisit: -31.66
  invalid: -45.44
