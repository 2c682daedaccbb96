# DARP-style region partition: balanced connected regions, one per UAV, each toured from its start.
# Past time_limit, balancing stops and the best partition toured so far is kept (an error if
# the first one's tours are not done yet).
name: partition
iterations: 200  # rounds of balancing the regions' loads (stops early once balanced)
