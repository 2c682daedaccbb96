# The lawnmower sweep (by rows or by columns, the better), split among the UAVs, with
# shortest-path transfers around obstacles. Past time_limit the sweep by rows is kept without
# trying columns (an error if the sweep by rows is not done yet).
name: boustrophedon
