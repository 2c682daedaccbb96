# The paper's 7x7 map (Puente-Castro et al.); '.' free, '#' obstacle, row 0 at the top.
name: "7x7"
path: null
grid:
  - "......."
  - ".#...#."
  - ".#.#..."
  - ".#...#."
  - "...#.#."
  - ".#...#."
  - "......."
starts: null  # null = every UAV on (0,0), as in the paper; or a list of [row, col], one per UAV
