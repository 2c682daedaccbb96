# A generated map (uavswarm/task/generator.py): `map=random map.height=12 map.width=16 map.seed=3`.
# The same keys give the same map on every machine; the number of UAVs is the run's `uavs`.
# Every free cell is reachable from the starts (disconnected pockets become obstacles).
kind: random
name: rand${map.height}x${map.width}-${map.shape}-d${map.density}-s${map.seed}  # names the run
path: null           # unused: the grid is generated
grid: null           # unused: the grid is generated
starts: null         # unused: laid out by map.launch
height: 12           # rows, at least 2 (height x width at most 1024 x 1024)
width: 12            # columns, at least 2
density: 0.2         # share of obstacle cells in [0, 1) (approximate: pockets cut off are added)
shape: mixed         # cells (single cells), blocks (rectangles 1-4 cells a side), walls (straight lines with a 1-2 cell gap), mixed
launch: corner       # corner (all UAVs on the free cell nearest a seeded corner), anywhere (one shared random cell), spread (one cell per UAV)
seed: 0              # non-negative integer; the suite's seeds are 10,000,000 and up (docs/generalist/suite.md)
