# DARP+STC (uavswarm/planners/stc.py): the partition planner's balanced connected regions, each
# covered by its own spanning-tree tour from its UAV's start; the partition flown in the fewest
# total actions is kept. Past time_limit, balancing stops with the best so far (an error if the
# first partition's tours are not done yet).
name: darp
iterations: 200  # rounds of balancing the regions' loads (stops early once balanced)
