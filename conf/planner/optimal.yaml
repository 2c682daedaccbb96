# The exact minimum of `objective`, proven: iterative deepening over CP-SAT feasibility models.
# Needs OR-Tools (pip install 'uavswarm[exact]').
name: optimal
workers: 1  # CP-SAT search threads; 1 gives the same plan on every run
