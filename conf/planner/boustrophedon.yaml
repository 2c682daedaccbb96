# The lawnmower sweep (by rows or by columns, the better), split among the UAVs, with
# shortest-path transfers around obstacles.
name: boustrophedon
