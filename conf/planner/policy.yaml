# The generalist policy (uavswarm/planners/policy.py): its greedy flight, invalid moves masked;
# a UAV that flies a map crossing without covering a cell (height + width actions, or the longest
# shortest path between two free cells where walls make that longer; above 4,096 free cells a bound
# on it) is flown by the fallback (a shortest path to the nearest uncovered cell) until it covers
# one; plan.json's details count those fallback moves. Needs no training on the map: the weights
# come from `make generalist`.
name: policy
checkpoint: ""  # a generalist.pt; "" = the shipped weights, uavswarm/data/generalist.pt
rollouts: 0     # the search: this many more flights drawn from the softmax of the Q-values (temperatures 0.05-1.5), best kept; stops at time_limit
                # (up to 16,384 free cells eight fly side by side, in turn drawn whole, the best one's end redrawn,
                # or the best one with one move changed and the rest greedy: policy.search_alone; a flight that
                # can no longer beat the best by a lower bound is given up, and a best flight at the bound ends the search)
seed: 0         # the search's random stream
opening: 256    # with several UAVs the search first flies greedily from every distinct way to open the flight, as many
                # moves deep as there are at most this many (policy.openings); 0 = none
endgame: true   # the search's endgame (endgame.py): when no one-move change shortens the best flight, its end
                # is flown again by exact branch and bound (at most 40 cells back, 20,000 states) where that is shorter
polish: 0       # K > 0: the search ends at half the time limit, and planner=improve's route local search polishes its
                # best flight with the rest (cells moved between the UAVs' routes, each route reordered, then up to K
                # kicks from the stream seed; no exact stage); the better plan is kept, details.polish says what it did
