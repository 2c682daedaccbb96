# The nine departures of the authors' code from textbook Q-learning (docs/reproduction.md). Each switch's
# first value is the authors' behaviour (these defaults); the second the textbook alternative.
td_target: argmax_index        # 1: gamma * argmax index, no terminal case | max_value: r + gamma * max Q(s'), 0 at terminal
output: softmax                # 2: softmax output layer | linear
train_map_plane: zeros         # 3: map plane zeroed in training inputs | map: as when acting
obstacle_marking: after_first_cycle  # 4: obstacles shown visited after the first cycle (U counts them in it) | never
positions_plane: trail         # 5: positions OR-ed over the cycle, never cleared (2+ UAVs) | current
global_net_reset: every_episode  # 6: global network created afresh every episode | never
uav_identity: none             # 7: all UAVs see the same input | own_plane: a 4th plane marks the observing UAV
global_memory: per_uav         # 8: global mode trains on each UAV's own memory (the code) | collective (the paper's text)
next_state: own_move           # 9: stored next state = snapshot + this UAV's move only | after_cycle: the state after the cycle
