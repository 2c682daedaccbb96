# Spanning-tree coverage for a swarm (uavswarm/planners/stc.py, after Gabriely and Rimon; Hazon and
# Kaminka): a spanning tree over the map's free 2x2 blocks, the Hamiltonian cycle around it, the
# cells outside full blocks inserted where they lengthen it least, the tour split among the UAVs
# to minimise the longest transfer plus stretch. Best of four block offsets and two directions;
# past time_limit the best so far (an error if the first is not done yet).
name: stc
