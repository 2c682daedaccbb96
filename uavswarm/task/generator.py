"""Random grid maps from a seed (``map=random``, and the benchmark suite's maps).

A :class:`MapSpec` names a map completely: its size, obstacle density and shape, how the UAVs
are launched, how many UAVs, and a seed. :func:`generate_map` turns it into a :class:`Map`,
the same one on every machine and Python version: every draw is an integer draw of
``random.Random`` (``randrange``), never ``hash()``, ``shuffle`` or ``sample``.

How a map is made (one *attempt*):

1. Obstacle pieces are placed at random until ``round(density * height * width)`` cells are
   obstacles (the last piece is cut short at that count): single cells, rectangular blocks 1-4
   cells a side (buildings), straight walls with a gap of 1-2 cells, or a random mix of the three.
2. Only the largest connected free region is kept (4-neighbour moves); every other free cell
   becomes an obstacle, so every free cell is reachable from the starts. The final density is
   therefore at least the requested one, and close to it: an attempt that loses more than
   ``MAX_LOST_FRACTION`` of its free cells this way is redrawn.
3. The starts are laid in that region: ``corner``, all UAVs on the free cell nearest a corner
   chosen by the seed; ``anywhere``, all on one random free cell; ``spread``, one distinct random
   free cell per UAV.

Attempt ``k`` draws from ``random.Random(seed * ATTEMPTS + k)``; after ``ATTEMPTS`` attempts the
one with the largest region is taken, or a :class:`MapError` raised when it has fewer free cells
than UAVs. ``python -m uavswarm.task.generator --height 12 --width 16 ...`` prints a map in the
text format ``map=file`` reads.
"""

from __future__ import annotations

import argparse
import math
import random
import sys
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from uavswarm.errors import MapError, UavswarmError, exit_on_user_error
from uavswarm.task.maps import MAX_MAP_CELLS, MOVES, Cell, Map, make_map

SHAPES = ("cells", "blocks", "walls", "mixed")
LAUNCHES = ("corner", "anywhere", "spread")
ATTEMPTS = 16
# An attempt whose disconnected pockets hold more than this share of its free cells is redrawn
# (they would become obstacles and push the density well past the requested one).
MAX_LOST_FRACTION = 0.1
# The map=random config keys besides name/path/grid/starts (uavs come from the run's `uavs`).
OPTION_KEYS = ("height", "width", "density", "shape", "launch", "seed")


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class MapSpec:
    """Everything that decides a generated map (see the module docstring).

    Attributes:
        height, width: rows and columns, each at least 2.
        density: requested share of obstacle cells, in [0, 1).
        shape: ``cells``, ``blocks``, ``walls`` or ``mixed``.
        launch: ``corner``, ``anywhere`` or ``spread``.
        uavs: number of UAVs, at least 1.
        seed: a non-negative integer.
    """

    height: int
    width: int
    density: float = 0.2
    shape: str = "mixed"
    launch: str = "corner"
    uavs: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        for key in ("height", "width"):
            value = getattr(self, key)
            if not _is_int(value) or value < 2:
                raise MapError(f"map.{key} must be an integer of at least 2, got {value!r}")
        if self.height * self.width > MAX_MAP_CELLS:
            raise MapError(f"a {self.height}x{self.width} map has more than {MAX_MAP_CELLS} cells (1024 x 1024)")
        density = self.density
        if isinstance(density, bool) or not isinstance(density, int | float) or not math.isfinite(density):
            raise MapError(f"map.density must be a number in [0, 1), got {density!r}")
        if not 0 <= density < 1:
            raise MapError(f"map.density must be in [0, 1) (the share of obstacle cells), got {density!r}")
        if self.shape not in SHAPES:
            raise MapError(f"unknown map.shape {self.shape!r}: use one of {', '.join(SHAPES)}")
        if self.launch not in LAUNCHES:
            raise MapError(f"unknown map.launch {self.launch!r}: use one of {', '.join(LAUNCHES)}")
        if not _is_int(self.uavs) or self.uavs < 1:
            raise MapError(f"the number of UAVs must be a positive integer, got {self.uavs!r}")
        if not _is_int(self.seed) or self.seed < 0:
            raise MapError(f"map.seed must be a non-negative integer, got {self.seed!r}")

    @property
    def obstacles(self) -> int:
        """The obstacle count the placement aims at."""
        return round(self.density * self.height * self.width)

    @property
    def name(self) -> str:
        """The default map name, e.g. ``rand12x16-blocks-d0.2-s7`` (as ``conf/map/random.yaml`` builds it)."""
        return f"rand{self.height}x{self.width}-{self.shape}-d{self.density:g}-s{self.seed}"


def generate_map(spec: MapSpec, name: str | None = None) -> Map:
    """The map of ``spec`` (deterministic), named ``name`` or ``spec.name``.

    Raises:
        MapError: the density leaves fewer free cells than UAVs, or no attempt has a connected
            free region of at least ``spec.uavs`` cells.
    """
    cells = spec.height * spec.width
    free = cells - spec.obstacles
    if free < spec.uavs:
        raise MapError(
            f"map.density={spec.density:g} leaves {free} free cell(s) of {cells} for {spec.uavs} UAV(s): lower it"
        )
    best: tuple[list[Cell], random.Random] | None = None
    for attempt in range(ATTEMPTS):
        rng = random.Random(spec.seed * ATTEMPTS + attempt)
        region = _largest_region(_place_obstacles(spec, rng))
        if best is None or len(region) > len(best[0]):
            best = (region, rng)  # the starts are drawn next from this attempt's stream
        if len(region) >= spec.uavs and len(region) >= (1 - MAX_LOST_FRACTION) * free:
            break
    region, rng = best
    if len(region) < spec.uavs:
        raise MapError(
            f"{spec.name}: no connected free region of {spec.uavs} cells in {ATTEMPTS} attempts "
            f"(largest {len(region)}): lower map.density or use another shape"
        )
    keep = set(region)
    grid = ["".join("." if (r, c) in keep else "#" for c in range(spec.width)) for r in range(spec.height)]
    return make_map(name or spec.name, grid, spec.uavs, _starts(spec, region, rng))


def _place_obstacles(spec: MapSpec, rng: random.Random) -> list[list[bool]]:
    """A grid of obstacle flags with exactly ``spec.obstacles`` set."""
    blocked = [[False] * spec.width for _ in range(spec.height)]
    left = spec.obstacles
    kinds = ("cells", "blocks", "walls")
    while left > 0:
        shape = kinds[rng.randrange(3)] if spec.shape == "mixed" else spec.shape
        for r, c in _piece(shape, spec.height, spec.width, rng):
            if left and not blocked[r][c]:
                blocked[r][c] = True
                left -= 1
    return blocked


def _piece(shape: str, height: int, width: int, rng: random.Random) -> list[Cell]:
    """The cells of one obstacle piece of ``shape`` at a random place (inside the map)."""
    if shape == "cells":
        return [(rng.randrange(height), rng.randrange(width))]
    if shape == "blocks":
        h, w = rng.randrange(1, min(4, height) + 1), rng.randrange(1, min(4, width) + 1)
        top, left = rng.randrange(height - h + 1), rng.randrange(width - w + 1)
        return [(top + i, left + j) for i in range(h) for j in range(w)]
    # A wall: a straight line at least a third of the map across, broken by gaps of 1-2 cells
    # every 3-8 cells so that crossing walls seldom close a pocket off.
    horizontal = rng.randrange(2) == 0
    span = width if horizontal else height
    length = rng.randrange(min(span, max(3, span // 3)), span + 1)
    start, line = rng.randrange(span - length + 1), rng.randrange(height if horizontal else width)
    steps, i = [], 0
    while i < length:
        solid = rng.randrange(3, 9)
        steps += range(i, min(i + solid, length))
        i += solid + rng.randrange(1, 3)
    return [(line, start + i) if horizontal else (start + i, line) for i in steps]


def _largest_region(blocked: list[list[bool]]) -> list[Cell]:
    """The largest 4-connected set of free cells, in row-major order (the first found wins a tie)."""
    height, width = len(blocked), len(blocked[0])
    seen = [[False] * width for _ in range(height)]
    best: list[Cell] = []
    for r in range(height):
        for c in range(width):
            if blocked[r][c] or seen[r][c]:
                continue
            seen[r][c] = True
            region, queue = [], deque([(r, c)])
            while queue:
                cell = queue.popleft()
                region.append(cell)
                for dr, dc in MOVES[:4]:
                    nr, nc = cell[0] + dr, cell[1] + dc
                    if 0 <= nr < height and 0 <= nc < width and not blocked[nr][nc] and not seen[nr][nc]:
                        seen[nr][nc] = True
                        queue.append((nr, nc))
            if len(region) > len(best):
                best = region
    return sorted(best)


def _starts(spec: MapSpec, region: list[Cell], rng: random.Random) -> list[Cell]:
    """The start cells in ``region`` (sorted) for ``spec.launch``: one shared cell or one per UAV."""
    if spec.launch == "corner":
        corner = ((0, 0), (0, spec.width - 1), (spec.height - 1, 0), (spec.height - 1, spec.width - 1))
        cr, cc = corner[rng.randrange(4)]
        return [min(region, key=lambda cell: (abs(cell[0] - cr) + abs(cell[1] - cc), cell))]
    if spec.launch == "anywhere":
        return [region[rng.randrange(len(region))]]
    pool = list(region)  # spread: a partial Fisher-Yates draw of distinct cells
    for i in range(spec.uavs):
        j = rng.randrange(i, len(pool))
        pool[i], pool[j] = pool[j], pool[i]
    return pool[: spec.uavs]


def random_map_from_options(name, path, grid, n_uavs: int, starts, options: dict) -> Map:
    """The ``map=random`` branch of :func:`~uavswarm.task.maps.map_from_config`."""
    unknown = sorted(set(options) - set(OPTION_KEYS))
    if unknown:
        raise MapError(f"unknown key(s) in map: {', '.join(unknown)} (map=random takes {', '.join(OPTION_KEYS)})")
    for key, value in (("path", path), ("grid", grid), ("starts", starts)):
        if value is not None:
            raise MapError(f"map=random draws its own grid and starts (map.launch): map.{key} must be null")
    if "height" not in options or "width" not in options:
        raise MapError("map=random needs map.height and map.width")
    spec = MapSpec(uavs=n_uavs, **options)
    return generate_map(spec, name)


def map_text(layout: Map) -> str:
    """The grid as ``.``/``#`` lines, the text format ``map=file`` reads."""
    return "\n".join(layout.grid) + "\n"


def main(argv: list[str] | None = None) -> None:
    """Print (or write with ``--out``) the map of one spec and its starts."""
    parser = argparse.ArgumentParser(prog="python -m uavswarm.task.generator", description=__doc__.split("\n")[0])
    parser.add_argument("--height", type=int, required=True)
    parser.add_argument("--width", type=int, required=True)
    parser.add_argument("--density", type=float, default=0.2)
    parser.add_argument("--shape", default="mixed", help=", ".join(SHAPES))
    parser.add_argument("--launch", default="corner", help=", ".join(LAUNCHES))
    parser.add_argument("--uavs", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="write the grid here instead of printing it")
    parser.error = lambda message: exit_on_user_error(UavswarmError(message))  # one line, status 2
    args = parser.parse_args(argv)
    try:
        spec = MapSpec(args.height, args.width, args.density, args.shape, args.launch, args.uavs, args.seed)
        layout = generate_map(spec)
        shared = len(set(layout.starts)) == 1  # one shared launch cell is written once
        starts = "[" + ",".join(f"[{r},{c}]" for r, c in layout.starts[: 1 if shared else None]) + "]"
        if args.out:
            try:
                args.out.write_text(map_text(layout))
            except OSError as error:
                raise UavswarmError(f"cannot write {args.out}: {error}") from None
            print(f"{layout.name}: {layout.free_cells} free cells, written to {args.out}")
        else:
            print(map_text(layout), end="")
        print(f"starts: {starts}  (map=file map.path=FILE 'map.starts={starts}')")
    except UavswarmError as error:
        exit_on_user_error(error)


if __name__ == "__main__":
    main(sys.argv[1:])
