# The paper's 8x8 map (Puente-Castro et al.); '.' free, '#' obstacle, row 0 at the top.
name: "8x8"
path: null
grid:
  - ".....##."
  - "...#.#.."
  - "..#....#"
  - ".#....#."
  - "...#.#.."
  - "..#....."
  - ".#.....#"
  - "#.....##"
starts: null  # null = every UAV on (0,0), as in the paper; or a list of [row, col], one per UAV
