# The generalist coverage policy: `python -m uavswarm.generalist` (make generalist).
# One DQN over random maps (uavswarm/algorithms/generalist/); every key is documented once, here.
seed: 0                 # the run's seed: its network, its training maps, its exploration
# training maps (uavswarm/algorithms/generalist/maps.py): never a suite map
min_size: 5             # each side uniform in [min_size, max_size] (square half the time)
max_size: 16            # also the padded size of every replica
max_uavs: 8             # swarm size uniform in [1, max_uavs], at most a tenth of the cells
max_density: 0.3        # obstacle density uniform in [0, max_density]
# network (uavswarm/algorithms/generalist/net.py)
radius: 5               # the egocentric window is (2 radius + 1) cells a side
channels: 16            # convolution channels
hidden: 128             # hidden width of the MLP head
# DQN (TorchRL DQNLoss, Double DQN, Huber loss, TD(0); SoftUpdate; Adam)
lr: 3.0e-04
gamma: 0.99
tau: 0.005              # soft target update per gradient step
batch_size: 128         # transitions per gradient step
buffer_size: 50000      # uniform replay memory (transitions, FIFO)
learning_starts: 2000   # transitions stored before the first update
update_every: 2         # collector steps (one action in every replica) per gradient step
grad_clip: 10.0
imitation: 1.0          # weight of DQfD's large-margin loss towards the teacher's moves (0: plain DQN)
margin: 0.8             # its margin (DQfD's value): the TD loss overrules the teacher past it
epsilon_start: 0.3      # epsilon-greedy over the valid moves, annealed linearly ...
epsilon_end: 0.02       # ... to this ...
epsilon_fraction: 0.3   # ... over this fraction of the steps
# expert iteration (uavswarm/algorithms/generalist/expert.py): the search's best flights imitated
method: dqn             # dqn: the DQN above (from a fresh network or init); expert: from init, expert iteration over random training maps
expert_maps: 300        # expert iteration: maps (rounds), each its own training map, never a suite map
expert_search: branch   # branch: one-move changes of the greedy flight, each completed greedily (a rollout policy); all: the plan-time search's three kinds
expert_flights: 1000    # flights of each map's search at most (no time limit: the same on every run)
expert_updates: 4       # Adam steps (lr) of the large-margin loss (margin) on batch_size states of the memory (buffer_size) per map
expert_eval_every: 25   # maps between greedy flights of the validation maps (best weights kept; also before the first)
# experience and bookkeeping
envs: 32                # replicas stepped together, each on its own map
steps: 30000            # training budget: collector steps (envs transitions each)
eval_every: 10000       # steps between greedy flights of the validation maps (best weights kept)
eval_maps: 0            # fly only the first eval_maps validation maps (0: all twelve)
checkpoint_every: 5000  # steps between checkpoints (0: only at SIGINT/SIGTERM)
init: ""                # weights to start from (a generalist.pt); "" = a fresh network (from seed)
tune_map: ""            # fine-tuning: a suite case (e.g. paper-9x9-3uav) to tune on; "" = random training maps
tune_method: search     # search: rounds of planner=policy's search, its best flight imitated (tuning.py); dqn: the DQN loop on the one map
tune_mode: global       # search fine-tuning: global, the one shared network; local, a copy of it per UAV (the paper's modes)
tune_rounds: 12         # search fine-tuning: rounds at most ...
tune_patience: 0        # ... or stop after this many in a row without a shorter flight (0: never stop early)
tune_flights: 2000      # flights of each round's search (no time limit: the same on every run)
tune_updates: 100       # Adam steps (lr) of the large-margin loss (margin) on the best flight's states per round
tune_polish: 1000       # search fine-tuning: a round's new best flight is polished by planner=improve's route local search
                        # with this many kicks (planner=policy's polish; no time limit; 0: none), then imitated
device: cpu             # cpu or cuda
threads: 1              # torch CPU threads
progress: true          # a progress bar on stderr
out: null               # the run directory; null: outputs/generalist/<config id>

hydra:
  job:
    chdir: false
  run:
    dir: ${oc.select:out,outputs/generalist/${config_id:}}
  output_subdir: null
