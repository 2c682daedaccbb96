# Every departure undone (see authors.yaml for what each switch means).
td_target: max_value
output: linear
train_map_plane: map
obstacle_marking: never
positions_plane: current
global_net_reset: never
uav_identity: own_plane
global_memory: collective
next_state: after_cycle
