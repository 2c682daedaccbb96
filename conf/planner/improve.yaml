# Route local search (uavswarm/planners/improve.py): the best of greedy, boustrophedon and
# partition, then cells moved from the longest route into the others while that shortens the
# longest route, until time_limit or a local optimum. Deterministic. plan.json's details: the
# starting planner, the rounds, the longest route before and after.
name: improve
