# DARP-style region partition: balanced connected regions, one per UAV, each toured from its start.
name: partition
iterations: 200  # rounds of balancing the regions' loads (stops early once balanced)
