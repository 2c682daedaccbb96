"""Grid maps: the paper's five, user files, start cells and validation.

A map is a rectangle of cells, ``.`` free and ``#`` obstacle, row 0 at the top. The paper's maps
live in ``conf/map/<name>.yaml`` (the Hydra config group doubles as the map library); user maps
are text files in ASCII or in the authors' numeric format (rows of 0/1 numbers, 1 = free).
Every problem is raised as :class:`~uavswarm.errors.MapError` with a one-line message.
"""

from __future__ import annotations

import re
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from uavswarm.errors import MapError
from uavswarm.task.georef import GeoReference

MAP_CONFIG_DIR = Path(__file__).resolve().parents[2] / "conf" / "map"
PAPER_MAPS = ("5x5", "6x6", "7x7", "8x8", "9x9")

# Row and column offsets of the actions: 0 north (row-1), 1 east, 2 south, 3 west, 4 hover.
MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1), (0, 0))
# Past this a map is refused before it is parsed (the environment takes at most 256 x 256, see
# ``uavswarm.task.env.MAX_CELLS``; the planners the whole range).
MAX_MAP_CELLS = 1024 * 1024

Cell = tuple[int, int]


@dataclass(frozen=True)
class Map:
    """A validated grid map with one start cell per UAV.

    Attributes:
        name: short name (``"8x8"`` or a file's stem).
        grid: rows as strings, ``.`` free and ``#`` obstacle.
        starts: one ``(row, col)`` per UAV.
        geo: where the grid lies on the Earth, for a map made from a field (``map=geo``), else None.
    """

    name: str
    grid: list[str]
    starts: list[Cell]
    geo: GeoReference | None = None

    @property
    def height(self) -> int:
        return len(self.grid)

    @property
    def width(self) -> int:
        return len(self.grid[0])

    @property
    def free_cells(self) -> int:
        """Number of free (coverable) cells."""
        return sum(row.count(".") for row in self.grid)

    def is_free(self, row: int, col: int) -> bool:
        return 0 <= row < self.height and 0 <= col < self.width and self.grid[row][col] == "."

    def to_dict(self) -> dict:
        """The JSON form used in ``results.json`` and ``plan.json`` (``"geo"`` only when geo-referenced)."""
        data = {"name": self.name, "grid": list(self.grid), "starts": [list(s) for s in self.starts]}
        if self.geo is not None:
            data["geo"] = self.geo.to_dict()
        return data


def parse_grid(text: str, source: str = "map") -> list[str]:
    """Parse map text in ASCII (``.``/``#``) or numeric (0/1 per cell, 1 = free) form."""
    lines = [line.strip() for line in text.splitlines()]
    lines = [line for line in lines if line]
    if not lines:
        raise MapError(f"{source}: the map is empty")
    numeric = all(_is_number(tok) for tok in _tokens(lines[0]))
    rows = []
    for number, line in enumerate(lines, start=1):
        rows.append(_numeric_row(line, number, source) if numeric else _ascii_row(line, number, source))
    widths = {len(row) for row in rows}
    if len(widths) > 1:
        counts = ", ".join(f"row {i} has {len(r)}" for i, r in enumerate(rows, start=1) if len(r) != len(rows[0]))
        raise MapError(f"{source}: ragged rows: row 1 has {len(rows[0])} cells but {counts}")
    return rows


def _tokens(line: str) -> list[str]:
    return [tok for tok in re.split(r"[\s,;]+", line) if tok]


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _numeric_row(line: str, number: int, source: str) -> str:
    cells = []
    for tok in _tokens(line):
        value = float(tok) if _is_number(tok) else None
        if value not in (0.0, 1.0):
            raise MapError(f"{source}: line {number}: unknown value {tok!r} (numeric maps use 1 = free, 0 = obstacle)")
        cells.append("." if value == 1.0 else "#")
    return "".join(cells)


def _ascii_row(line: str, number: int, source: str) -> str:
    bad = sorted(set(line) - {".", "#"})
    if bad:
        shown = ", ".join(repr(c) for c in bad)
        raise MapError(f"{source}: line {number}: unknown character {shown} (use '.' free, '#' obstacle)")
    return line


def make_map(
    name: str,
    grid: Sequence[str],
    n_uavs: int = 1,
    starts: Sequence[Sequence[int]] | None = None,
    *,
    geo: GeoReference | None = None,
) -> Map:
    """Validate ``grid`` and ``starts`` and build a :class:`Map` for ``n_uavs`` UAVs.

    ``starts`` may be None (every UAV on (0,0), as in the paper), one cell (shared by all UAVs)
    or one cell per UAV. ``geo``, when given, must describe a grid of the same size.
    """
    if not isinstance(n_uavs, int) or isinstance(n_uavs, bool) or n_uavs < 1:
        raise MapError(f"the number of UAVs must be a positive integer, got {n_uavs!r}")
    size = sum(len(row) for row in grid or [])
    if size > MAX_MAP_CELLS:
        raise MapError(f"{name}: {size} cells; maps have at most {MAX_MAP_CELLS} (1024 x 1024)")
    grid = parse_grid("\n".join(grid or []), name)
    layout = Map(name, grid, [])
    if layout.free_cells == 0:
        raise MapError(f"{name}: the map has no free cell")
    cells = _start_cells(name, layout, n_uavs, starts)
    unreachable = _unreachable(layout, cells)
    if unreachable:
        shown = ", ".join(f"({r},{c})" for r, c in unreachable[:5])
        more = f" and {len(unreachable) - 5} more" if len(unreachable) > 5 else ""
        raise MapError(f"{name}: {len(unreachable)} free cell(s) cannot be reached from any start: {shown}{more}")
    if geo is not None and (geo.height, geo.width) != (layout.height, layout.width):
        raise MapError(
            f"{name}: the geo-reference is {geo.height}x{geo.width}, the grid {layout.height}x{layout.width}"
        )
    return Map(name, grid, cells, geo)


def _start_cells(name: str, layout: Map, n_uavs: int, starts: Sequence[Sequence[int]] | None) -> list[Cell]:
    if starts is None:
        starts = [(0, 0)]
    shape = "one [row, col] pair or a list of them, e.g. [[0,0],[4,4]]"
    if isinstance(starts, (str, bytes)) or not isinstance(starts, Sequence):
        raise MapError(f"{name}: map.starts must be {shape}, got {starts!r}")
    starts = list(starts)
    if len(starts) == 2 and all(isinstance(v, int) for v in starts):
        starts = [starts]  # a single [row, col] pair
    if not starts or not all(isinstance(s, Sequence) and not isinstance(s, (str, bytes)) for s in starts):
        raise MapError(f"{name}: map.starts must be {shape}, got {starts!r}")
    if len(starts) not in (1, n_uavs):
        raise MapError(f"{name}: {len(starts)} start cells given for {n_uavs} UAV(s); give one or one per UAV")
    cells = []
    for start in starts:
        if len(start) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in start):
            raise MapError(f"{name}: a start cell must be [row, col] integers, got {list(start)!r}")
        row, col = int(start[0]), int(start[1])
        if not (0 <= row < layout.height and 0 <= col < layout.width):
            raise MapError(f"{name}: start ({row},{col}) is off the {layout.height}x{layout.width} map")
        if not layout.is_free(row, col):
            raise MapError(f"{name}: start ({row},{col}) is on an obstacle")
        cells.append((row, col))
    return cells * n_uavs if len(cells) == 1 else cells


def _unreachable(layout: Map, starts: list[Cell]) -> list[Cell]:
    seen = set(starts)
    queue = deque(starts)
    while queue:
        row, col = queue.popleft()
        for dr, dc in MOVES[:4]:
            nxt = (row + dr, col + dc)
            if nxt not in seen and layout.is_free(*nxt):
                seen.add(nxt)
                queue.append(nxt)
    return [
        (r, c) for r in range(layout.height) for c in range(layout.width) if layout.is_free(r, c) and (r, c) not in seen
    ]


def read_map_file(path: str | Path) -> list[str]:
    """Read a map file (ASCII or numeric) into grid rows."""
    path = Path(path)
    if not path.is_file():
        raise MapError(f"map file not found: {path}")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise MapError(f"cannot read map file {path}: {error}") from None
    return parse_grid(text, str(path))


def load_map(name_or_path: str | Path, n_uavs: int = 1, starts: Sequence[Sequence[int]] | None = None) -> Map:
    """Load one of the paper's maps by name (``"5x5"`` ... ``"9x9"``) or a map file by path."""
    name = str(name_or_path)
    if name in PAPER_MAPS:
        config = yaml.safe_load((MAP_CONFIG_DIR / f"{name}.yaml").read_text())
        return make_map(name, config["grid"], n_uavs, starts if starts is not None else config.get("starts"))
    path = Path(name)
    if not path.exists() and path.suffix == "" and "/" not in name:
        known = ", ".join(PAPER_MAPS)
        raise MapError(f"unknown map {name!r}: use one of {known} or the path of a map file")
    return make_map(path.stem, read_map_file(path), n_uavs, starts)


MAP_KINDS = ("grid", "geo", "image", "random")


def map_from_group(map_cfg: dict, n_uavs: int) -> Map:
    """:func:`map_from_config` of a composed ``map`` group (a plain dict), for ``n_uavs`` UAVs."""
    options = {k: v for k, v in map_cfg.items() if k not in ("name", "path", "grid", "starts")}
    return map_from_config(
        map_cfg.get("name"), map_cfg.get("path"), map_cfg.get("grid"), n_uavs, map_cfg.get("starts"), options
    )


def map_from_config(
    name: str | None,
    path: str | None,
    grid: Sequence[str] | None,
    n_uavs: int,
    starts,
    options: dict | None = None,
) -> Map:
    """Build a map from the ``map`` config group: an inline grid, or a file when ``path`` is set.

    ``options`` carries the group's other keys: ``kind`` (``geo``: a field, see
    :mod:`uavswarm.task.geo`; ``image``: a picture, see :mod:`uavswarm.task.image_map`;
    ``random``: a generated map for ``n_uavs`` UAVs, see :mod:`uavswarm.task.generator`; absent or
    ``grid``: a text map) and that kind's keys. An unknown key is one :class:`MapError`.
    """
    options = dict(options or {})
    kind = options.pop("kind", None) or "grid"
    if kind not in MAP_KINDS:
        raise MapError(f"unknown map.kind {kind!r}: use one of {', '.join(MAP_KINDS)}")
    if kind == "geo":
        from uavswarm.task.geo import geo_map_from_options

        return geo_map_from_options(name, path, n_uavs, starts, options)
    if kind == "image":
        from uavswarm.task.image_map import image_map_from_options

        return image_map_from_options(name, path, n_uavs, starts, options)
    if kind == "random":
        from uavswarm.task.generator import random_map_from_options

        return random_map_from_options(name, path, grid, n_uavs, starts, options)
    if options:
        raise MapError(
            f"unknown key(s) in map: {', '.join(sorted(options))} (a grid map takes name, path, grid, starts)"
        )
    if path == "???":  # Hydra's mark of a missing mandatory value
        raise MapError("map=file needs the file: map.path=FILE")
    if path:
        rows = read_map_file(path)
        return make_map(name or Path(path).stem, rows, n_uavs, starts)
    if not grid:
        raise MapError("the map config has neither a grid nor a path (use map=<name> or map=file map.path=FILE)")
    return make_map(name or "map", list(grid), n_uavs, starts)
