# Each UAV in index order steps towards its nearest unvisited cell (BFS distance; ties: the
# smallest (row, col), then the first move in action order). Each step searches only out to its
# target: seconds on a 300x300 map. Past time_limit before the plan is complete: an error.
name: greedy
