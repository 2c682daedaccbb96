# The paper's 5x5 map (Puente-Castro et al.); '.' free, '#' obstacle, row 0 at the top.
name: "5x5"
path: null
grid:
  - "....."
  - ".#.#."
  - "....."
  - ".#.#."
  - "....."
starts: null  # null = every UAV on (0,0), as in the paper; or a list of [row, col], one per UAV
