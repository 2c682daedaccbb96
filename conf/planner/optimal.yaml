# The exact minimum of `objective`, proven: iterative deepening over CP-SAT feasibility models.
# Needs OR-Tools (pip install 'uavswarm[exact]'). Seeded by greedy (always finished), then
# boustrophedon and partition while time_limit allows; past time_limit: the best plan so far and
# its proven bound. Refuses a map whose smallest model passes 1,000,000 Booleans (one per cell a
# UAV can be on at each of its moves: an open map of about 1,400 free cells), before planning.
name: optimal
workers: 1  # CP-SAT search threads; 1 gives the same plan on every run
