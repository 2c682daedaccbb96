"""Flights out of a ``plan.json`` or a ``results.json``: per UAV the cells it flies, per cycle
where every UAV is, and the straight legs of a path (``--merge``).

A UAV's cells are the start cell and then the cell it holds after each of its actions, in cycle
order (:func:`uavswarm.task.plots.path_cells`: an invalid move and a hover leave it in place).
After its last action a UAV stays where it is, so :func:`positions` has one row per cycle plus
the starting one.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from pathlib import Path

from uavswarm.errors import UavswarmError
from uavswarm.planners.plan_file import PLAN_FILE, plan_from_dict
from uavswarm.results import RESULTS_FILE, validate_results
from uavswarm.task.maps import Cell, Map, make_map
from uavswarm.task.plots import path_cells

FLIGHTS = ("best", "eval")


@dataclass(frozen=True)
class Flight:
    """One flight of a swarm on its map.

    Attributes:
        map: the map (its starts are the UAVs' start cells).
        map_dict: the file's ``map`` object as written (it may hold ``geo`` and ``outline``).
        actions: one list of action codes per UAV, in cycle order.
        label: where the flight came from (``plan.json (optimal)``, ``results.json seed 0 best``).
    """

    map: Map
    map_dict: dict
    actions: list[list[int]]
    label: str

    @property
    def cells(self) -> list[list[Cell]]:
        """Per UAV its start cell and the cell after each action."""
        return [path_cells(self.map, start, moves) for start, moves in zip(self.map.starts, self.actions)]

    @property
    def cycles(self) -> int:
        return max((len(moves) for moves in self.actions), default=0)

    def positions(self) -> list[list[Cell]]:
        """``positions()[k][i]``: UAV ``i``'s cell after cycle ``k`` (row 0: the starts)."""
        cells = self.cells
        return [[path[min(k, len(path) - 1)] for path in cells] for k in range(self.cycles + 1)]

    def shared(self) -> list[tuple[int, Cell, tuple[int, ...]]]:
        """``(cycle, cell, uavs)`` wherever several UAVs hold one cell after a cycle (the grid
        model allows it; cycle 0 is the start)."""
        found = []
        for k, cells in enumerate(self.positions()):
            for cell in dict.fromkeys(cells):
                uavs = tuple(i for i, other in enumerate(cells) if other == cell)
                if len(uavs) > 1:
                    found.append((k, cell, uavs))
        return found


def _load(path: Path) -> tuple[Path, dict]:
    if path.is_dir():
        for name in (PLAN_FILE, RESULTS_FILE):
            if (path / name).is_file():
                path = path / name
                break
        else:
            raise UavswarmError(f"{path}: holds neither a {PLAN_FILE} nor a {RESULTS_FILE}")
    try:
        data = json.loads(path.read_text())
    except OSError as error:
        raise UavswarmError(f"{path}: cannot read it: {error.strerror or error}") from None
    except ValueError as error:
        raise UavswarmError(f"{path}: not valid JSON: {error}") from None
    return path, data


def read_flight(source: str | Path, flight: str | None = None, seed: int | None = None) -> tuple[Path, Flight]:
    """The flight in ``source`` (a ``plan.json``, a ``results.json`` or a directory holding one).

    For a results file ``flight`` is ``best`` (default) or ``eval`` and ``seed`` defaults to the
    first seed whose chosen flight exists; a plan has one flight, and takes neither.

    Raises:
        UavswarmError: the file cannot be read, is neither kind, fails its schema, has no such
            seed, or the chosen flight does not exist (a seed that never covered the map has no
            best episode).
    """
    path, data = _load(Path(source))
    if flight is not None and flight not in FLIGHTS:
        raise UavswarmError(f"--flight must be one of {', '.join(FLIGHTS)}, got {flight!r}")
    if isinstance(data, dict) and "runs" in data:
        validate_results(data, path)
        return path, _results_flight(path, data, flight or "best", seed)
    if isinstance(data, dict) and "planner" in data:
        if flight is not None or seed is not None:
            raise UavswarmError(f"{path}: a plan has a single flight; --flight and --seed are for a results.json")
        plan = plan_from_dict(data, str(path))
        return path, Flight(plan.map, data["map"], plan.actions, f"{path.name} ({plan.planner})")
    raise UavswarmError(f"{path}: neither a plan.json nor a results.json")


def _results_flight(path: Path, data: dict, flight: str, seed: int | None) -> Flight:
    layout = data["map"]
    runs = data["runs"]
    if seed is not None:
        chosen = [run for run in runs if run["seed"] == seed]
        if not chosen:
            seeds = ", ".join(str(run["seed"]) for run in runs)
            raise UavswarmError(f"{path}: no seed {seed} (its seeds: {seeds})")
        record = chosen[0][flight]
        if not record:
            raise UavswarmError(f"{path}: seed {seed} has no {flight} flight ({flight} is null)")
    else:
        found = [run for run in runs if run[flight]]
        if not found:
            raise UavswarmError(f"{path}: no seed has a {flight} flight ({flight} is null in every run)")
        seed, record = found[0]["seed"], found[0][flight]
    plan_map = make_map(layout["name"], layout["grid"], len(layout["starts"]), layout["starts"])
    label = f"{path.name} seed {seed} {flight}"
    if flight == "eval" and not record["covered"]:
        label += f" (covers {record['coverage']:.0%} of the map)"
    return Flight(plan_map, layout, record["actions"], label)


# ---------------------------------------------------------------------------- straight legs
def turning_points(cells: list[Cell]) -> list[Cell]:
    """The ends of the straight legs of a path of unit moves: its first and last cell and every
    cell where it turns (a cell held for several cycles counts once)."""
    path = [cell for k, cell in enumerate(cells) if k == 0 or cell != cells[k - 1]]
    points = path[:1]
    for k in range(1, len(path) - 1):
        before = (path[k][0] - path[k - 1][0], path[k][1] - path[k - 1][1])
        after = (path[k + 1][0] - path[k][0], path[k + 1][1] - path[k][1])
        if before != after:
            points.append(path[k])
    if len(path) > 1:
        points.append(path[-1])
    return points


def expand_legs(points: list[Cell]) -> list[Cell]:
    """The cells along straight legs between consecutive points (the inverse of
    :func:`turning_points`, up to cells held for several cycles).

    Raises:
        UavswarmError: two consecutive points share neither a row nor a column.
    """
    cells = list(points[:1])
    for (r0, c0), (r1, c1) in itertools.pairwise(points):
        if r0 != r1 and c0 != c1:
            raise UavswarmError(f"the leg ({r0},{c0}) -> ({r1},{c1}) is not along a row or a column")
        steps = max(abs(r1 - r0), abs(c1 - c0))
        dr, dc = (r1 > r0) - (r1 < r0), (c1 > c0) - (c1 < c0)
        cells.extend((r0 + dr * s, c0 + dc * s) for s in range(1, steps + 1))
    return cells
