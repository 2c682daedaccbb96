# Route local search (uavswarm/planners/improve.py): greedy, boustrophedon, stc and partition read
# as one route per UAV, cells moved out of the longest route into the others while that shortens
# the longest route and each changed route reordered within itself (2-opt, or-opt), to a local
# optimum, then an iterated local search from the best of them
# until time_limit: random cells moved ("kicks"), the local search again, the result kept when it
# is no worse. Deterministic for a given seed when every kick finishes within time_limit.
# plan.json's details: the starting planner, the rounds, the longest route before and after, the
# kicks done and how many improved the routes, and what the exact stage did (optimal, bound, or why
# it did not run).
name: improve
kicks: 1000  # rounds of the iterated local search (0: the local search alone)
seed: 0      # the kicks' random stream
prove: true  # then, where the exact model fits, CP-SAT rules out the values below the plan with the time left
