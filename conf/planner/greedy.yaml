# Each UAV in index order steps towards its nearest unvisited cell (BFS distance; ties: the
# smallest (row, col), then the first move in action order).
name: greedy
