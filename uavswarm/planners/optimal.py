"""The exact optimum, proven, by iterative deepening over CP-SAT feasibility models.

The three objectives are all monotone in the UAVs' numbers of moves: if walks of ``l_i`` moves
can cover the map, so can longer ones (a UAV can always step back and forth). So each is found
by asking "can walks of these lengths cover the map?" for increasing values, starting from the
combinatorial lower bound of :mod:`uavswarm.planners.bounds` and stopping at the best heuristic
plan, which the search only has to beat:

* ``total_actions`` (the paper's metric): ``z`` actions in lock-step give UAV ``i`` exactly
  ``ceil((z - i) / n)`` of them. Below the incumbent each probe asks for the largest ``z`` of
  the lowest cycle not yet ruled out, so a "no" rules out a whole cycle at once and a "yes"
  leaves only which UAV completes coverage to settle, one action at a time.
* ``makespan``: every UAV ``T`` moves.
* ``sum_of_lengths``: walks that may stop early, at most ``S`` moves in all. (In lock-step a UAV
  planned to stay on its start must still move; in the rare case that its forced first step
  reaches a new cell, the plan's measured sum exceeds the model's and is reported unproven.)

A model is time-expanded: a Boolean per (UAV, step, cell) with exactly one cell per step, each
step next to the one before, every free cell on some UAV's walk. It only has variables where a
UAV can be: within its distance from the start and, the grid being a chessboard, on the colour
of the step's parity, which keeps the models small and the "no" answers quick. Stopping at the
time limit returns the best plan found with the proven bound (every smaller value ruled out).

OR-Tools is an optional dependency (``pip install 'uavswarm[exact]'``).
"""

from __future__ import annotations

import time
from itertools import pairwise

from uavswarm.errors import UavswarmError
from uavswarm.planners.bounds import Bounds
from uavswarm.planners.boustrophedon import boustrophedon
from uavswarm.planners.flight import Walk, fly, objective_value
from uavswarm.planners.greedy import greedy
from uavswarm.planners.grid import Grid
from uavswarm.planners.partition import partition


def optimal(grid: Grid, objective: str, time_limit: float, workers: int = 1) -> tuple[list[Walk], int]:
    """The walks of a plan minimising ``objective`` and the best proven lower bound on it (equal
    to the plan's value unless ``time_limit`` seconds ran out first, or see ``sum_of_lengths``
    above).

    ``workers`` is CP-SAT's number of search threads; one keeps the plan reproducible.
    """
    cp_model = _cp_model()
    deadline = time.monotonic() + time_limit
    n = grid.n_uavs
    best = min((plan(grid) for plan in (greedy, boustrophedon, partition)), key=lambda w: _value(grid, w, objective))
    best_value = _value(grid, best, objective)
    low = Bounds(grid).lower_bound(objective)
    try:
        while low < best_value:
            if objective == "total_actions":
                probe = min(n * -(-low // n), best_value - 1)  # the last action of low's cycle
                walks = _solve(cp_model, grid, deadline, workers, lengths=[-(-(probe - i) // n) for i in range(n)])
            elif objective == "makespan":
                probe = low
                walks = _solve(cp_model, grid, deadline, workers, lengths=[probe] * n)
            else:
                probe = low
                walks = _solve(cp_model, grid, deadline, workers, budget=probe)
            if walks is None:
                low = probe + 1
                continue
            value = _value(grid, walks, objective)
            if value < best_value:
                best, best_value = walks, value
            if value > probe:
                # Only with sum_of_lengths: a UAV planned to stay on its start must still move
                # in lock-step, and its forced first step reached a new cell. The model's
                # optimum stays a valid bound, but no plan is proven to reach it.
                break
    except _OutOfTimeError:
        pass  # the best plan so far, with every value below ``low`` ruled out
    return best, low


def _value(grid: Grid, walks: list[Walk], objective: str) -> int:
    return objective_value(fly(grid, walks), objective)


def _cp_model():
    try:
        from ortools.sat.python import cp_model
    except ImportError:
        raise UavswarmError(
            "planner 'optimal' needs OR-Tools: pip install 'uavswarm[exact]' (or pip install ortools)"
        ) from None
    return cp_model


class _OutOfTimeError(Exception):
    """The time limit passed before a model was built or answered."""


def _check(deadline: float) -> float:
    """Seconds left before ``deadline``; :class:`_OutOfTimeError` if none."""
    left = deadline - time.monotonic()
    if left <= 0:
        raise _OutOfTimeError
    return left


def _solve(
    cp_model, grid: Grid, deadline: float, workers: int, lengths: list[int] | None = None, budget: int | None = None
) -> list[Walk] | None:
    """Walks covering the map with exactly ``lengths[i]`` moves each, or (walks that may stop)
    with at most ``budget`` moves in all; None if there are none."""
    model = cp_model.CpModel()
    mobile = [bool(grid.neighbours[s]) for s in grid.starts]
    if budget is None:
        horizons = [length if m else 0 for length, m in zip(lengths, mobile)]
    else:
        # Walks of UAVs that share a start are interchangeable: ordered longest first (see
        # _break_symmetry), the k-th of a group has at most budget / k moves.
        horizons = [
            budget // (grid.starts[:i].count(s) + 1) if m else 0 for i, (s, m) in enumerate(zip(grid.starts, mobile))
        ]
    at, moving, covers = [], [], [[] for _ in range(len(grid))]
    for start, horizon in zip(grid.starts, horizons):
        steps = _walk(model, grid, start, horizon, deadline)
        # With a budget, flying[t] says the walk goes on to step t + 1; a cell counts only then.
        flying = [model.new_bool_var("") for _ in range(horizon)] if budget is not None else []
        for earlier, later in pairwise(flying):
            model.add_implication(later, earlier)
        for t, step in enumerate(steps[1:]):
            for cell, var in step.items():
                if budget is None:
                    covers[cell].append(var)
                else:
                    counted = model.new_bool_var("")
                    model.add_implication(counted, var)
                    model.add_implication(counted, flying[t])
                    covers[cell].append(counted)
        at.append(steps)
        moving.append(flying)
    starts = set(grid.starts)
    for cell, options in enumerate(covers):
        if cell not in starts:
            model.add_bool_or(options)
    _break_symmetry(model, grid, horizons, at, moving, budget is not None)
    if budget is not None:
        model.add(sum(sum(flying) for flying in moving) <= budget)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = _check(deadline)
    solver.parameters.num_workers = workers
    status = solver.solve(model)
    if status == cp_model.INFEASIBLE:
        return None
    if status == cp_model.UNKNOWN:
        raise _OutOfTimeError
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        raise RuntimeError(f"CP-SAT rejected the model: {solver.status_name(status)}")
    walks = []
    for steps, flying in zip(at, moving):
        walk = [next(cell for cell, var in step.items() if solver.value(var)) for step in steps]
        if budget is not None:
            walk = walk[: 1 + sum(solver.value(v) for v in flying)]
        walks.append(walk)
    return walks


def _walk(model, grid: Grid, start: int, horizon: int, deadline: float) -> list[dict]:
    """Per step ``0..horizon``, the Booleans "the UAV is on this cell", linked into a walk."""
    dist = grid.distances(start)
    steps: list[dict] = []
    for t in range(horizon + 1):
        _check(deadline)  # on large maps building the model alone takes seconds
        step = {cell: model.new_bool_var("") for cell, d in enumerate(dist) if 0 <= d <= t and (t - d) % 2 == 0}
        model.add_exactly_one(step.values())
        if steps:
            before = steps[-1]
            for cell, var in step.items():  # came from a neighbour ...
                model.add_bool_or([before[v] for v in grid.neighbours[cell] if v in before] + [~var])
            for cell, var in before.items():  # ... and goes to one (redundant, but it propagates)
                model.add_bool_or([step[v] for v in grid.neighbours[cell] if v in step] + [~var])
        steps.append(step)
    return steps


def _break_symmetry(model, grid: Grid, horizons: list[int], at: list[list[dict]], moving, stops: bool) -> None:
    """UAVs with the same start (and, for fixed lengths, the same number of moves) can swap
    walks, so only one order is searched: walks that may stop fly longest first; otherwise
    the earlier UAV's first move goes to a cell of index no larger than the later one's."""
    n = grid.n_uavs
    for i in range(n):
        for j in range(i + 1, n):
            if grid.starts[i] != grid.starts[j] or not horizons[j]:
                continue
            if stops:
                model.add(sum(moving[i]) >= sum(moving[j]))
            elif horizons[i] == horizons[j]:
                for a, first_i in at[i][1].items():
                    for b, first_j in at[j][1].items():
                        if b < a:
                            model.add_bool_or([~first_i, ~first_j])
