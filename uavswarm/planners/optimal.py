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
of the step's parity, which keeps the models small and the "no" answers quick.

The time limit (one :class:`~uavswarm.planners.grid.Deadline` for the whole run) reaches every
stage. The heuristic stage runs greedy to its end whatever the clock says (a plan must exist, and
greedy is the cheapest heuristic), then boustrophedon and partition while time is left (a
heuristic stopped by the deadline gives its best complete plan so far, if it has one). When the
deadline passes, at any stage (heuristics, building a model, CP-SAT's search), the search stops
and returns the best complete plan found with the proven bound (every smaller value ruled out);
a deadline that passes in the heuristic stage leaves the combinatorial lower bound of
:mod:`uavswarm.planners.bounds`.

Size guard: a model has about one Boolean per cell a UAV can be on at each of its moves, so its
size grows with the cells times the horizon, and CP-SAT takes about 3 KB of memory per Boolean
(measured: 3.4 GB for 1.25 million). :func:`model_booleans` counts them before anything is
built; a map whose smallest model (walks of the lower bound's lengths) would pass
``MAX_MODEL_BOOLEANS`` is refused with a :class:`~uavswarm.errors.UavswarmError` before the
heuristic stage, and if a later, longer probe would pass it the search stops there with the best
plan and the proven bound, as at the time limit. For ``total_actions`` and ``makespan`` the limit
is an open map of about 1,400 free cells (37x37), whatever the number of UAVs; ``sum_of_lengths``
models are about twice as large with one UAV (about 1,000 cells), more with several (every
UAV's walk may take the whole budget). The heuristics take any map ``make_plan`` accepts.

OR-Tools is an optional dependency (``pip install 'uavswarm[exact]'``).
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np

from uavswarm.errors import UavswarmError
from uavswarm.planners.bounds import Bounds
from uavswarm.planners.boustrophedon import boustrophedon
from uavswarm.planners.flight import Walk, fly, objective_value
from uavswarm.planners.greedy import greedy
from uavswarm.planners.grid import UNREACHABLE, Deadline, Grid, OutOfTimeError
from uavswarm.planners.partition import partition

# The most Booleans one CP-SAT model may have (about 3 GB of solver memory).
MAX_MODEL_BOOLEANS = 1_000_000


def optimal(grid: Grid, objective: str, deadline: Deadline, workers: int = 1) -> tuple[list[Walk], int]:
    """The walks of a plan minimising ``objective`` and the best proven lower bound on it (equal
    to the plan's value unless ``deadline`` passed first, a probe's model would have passed
    ``MAX_MODEL_BOOLEANS``, or see ``sum_of_lengths`` above).

    ``workers`` is CP-SAT's number of search threads; one keeps the plan reproducible.

    Raises:
        UavswarmError: OR-Tools is missing, or even the smallest model would pass
            ``MAX_MODEL_BOOLEANS`` (the map is too large for the exact search).
    """
    _cp_model()
    low = Bounds(grid).lower_bound(objective)
    smallest = model_booleans(grid, objective, low)
    if smallest > MAX_MODEL_BOOLEANS:
        raise UavswarmError(
            f"planner 'optimal': map {grid.layout.name!r} ({len(grid):,} free cells, {grid.n_uavs} UAV(s)) is too "
            f"large for the exact search: its smallest CP-SAT model for {objective} has {smallest:,} Booleans (one "
            f"per cell a UAV can be on at each of its moves), over the limit of {MAX_MODEL_BOOLEANS:,} (an open map "
            "of about 1,400 free cells; fewer for sum_of_lengths): "
            "use planner=improve, stc, greedy, partition or boustrophedon"
        )
    return deepen(grid, objective, deadline, _heuristic_plan(grid, objective, deadline), low, workers)


def deepen(
    grid: Grid, objective: str, deadline: Deadline, best: list[Walk], low: int, workers: int = 1
) -> tuple[list[Walk], int]:
    """The iterative deepening of the module docstring, from the proven bound ``low`` up to the
    value of the plan ``best``: the best plan found (``best`` unless a probe beats it) and the
    bound proven when it stops (at the plan's value, the deadline, or a probe past
    ``MAX_MODEL_BOOLEANS``). ``planner=improve`` calls it on its own plan (its exact stage).

    Raises:
        UavswarmError: OR-Tools is missing.
    """
    cp_model = _cp_model()
    n = grid.n_uavs
    best_value = _value(grid, best, objective)
    try:
        while low < best_value:
            if objective == "total_actions":
                probe = min(n * -(-low // n), best_value - 1)  # the last action of low's cycle
                lengths, budget = [-(-(probe - i) // n) for i in range(n)], None
            elif objective == "makespan":
                probe = low
                lengths, budget = [probe] * n, None
            else:
                probe = low
                lengths, budget = None, probe
            if model_booleans(grid, objective, probe) > MAX_MODEL_BOOLEANS:
                break  # the best plan so far, with every value below ``low`` ruled out
            walks = _solve(cp_model, grid, deadline, workers, lengths=lengths, budget=budget)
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
    except OutOfTimeError:
        pass  # the best plan so far, with every value below ``low`` ruled out
    return best, low


def _heuristic_plan(grid: Grid, objective: str, deadline: Deadline) -> list[Walk]:
    """The best of greedy (always finished), boustrophedon and partition (each while time is
    left, with its best complete plan so far), the first on ties."""
    candidates = [greedy(grid)]
    for heuristic in (boustrophedon, partition):
        try:
            candidates.append(heuristic(grid, deadline=deadline))
        except OutOfTimeError:
            break
    return min(candidates, key=lambda w: _value(grid, w, objective))


def horizons(grid: Grid, objective: str, value: int) -> list[int]:
    """Per UAV, the moves its walk may take in the model that asks whether ``objective`` can
    be ``value``."""
    n = grid.n_uavs
    mobile = [bool(grid.neighbours[s]) for s in grid.starts]
    if objective == "total_actions":
        lengths = [-(-(value - i) // n) for i in range(n)]
    elif objective == "makespan":
        lengths = [value] * n
    else:
        # Walks of UAVs that share a start are interchangeable: ordered longest first (see
        # _break_symmetry), the k-th of a group has at most budget / k moves.
        shared = [grid.starts[:i].count(s) + 1 for i, s in enumerate(grid.starts)]
        return [value // k if m else 0 for k, m in zip(shared, mobile)]
    return [length if m else 0 for length, m in zip(lengths, mobile)]


def model_booleans(grid: Grid, objective: str, value: int) -> int:
    """The Booleans of the model asking whether ``objective`` can be ``value``, counted without
    building it: per UAV and step ``t``, the cells within ``t`` moves of its start on the colour
    of ``t``'s parity (and with ``sum_of_lengths`` one more per step and per cell after the first)."""
    total = 0
    for start, horizon in zip(grid.starts, horizons(grid, objective, value)):
        dist = np.asarray(grid.distances(start), dtype=np.int64)
        counts = np.bincount(dist[dist != UNREACHABLE], minlength=horizon + 1)[: horizon + 1]
        # cells at a distance d <= t of t's parity: running sums over every other distance
        within = np.zeros(horizon + 1, dtype=np.int64)
        within[0::2] = np.cumsum(counts[0::2])
        within[1::2] = np.cumsum(counts[1::2])
        cells = int(within.sum())
        total += cells
        if objective == "sum_of_lengths":
            total += horizon + cells - int(within[0])
    return total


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


def _check(deadline: Deadline) -> float:
    """Seconds left before ``deadline``; :class:`OutOfTimeError` if none."""
    left = deadline.left()
    if left <= 0:
        raise OutOfTimeError
    return left


def _solve(
    cp_model, grid: Grid, deadline: Deadline, workers: int, lengths: list[int] | None = None, budget: int | None = None
) -> list[Walk] | None:
    """Walks covering the map with exactly ``lengths[i]`` moves each, or (walks that may stop)
    with at most ``budget`` moves in all; None if there are none."""
    model = cp_model.CpModel()
    if budget is None:
        mobile = [bool(grid.neighbours[s]) for s in grid.starts]
        steps_of = [length if m else 0 for length, m in zip(lengths, mobile)]
    else:
        steps_of = horizons(grid, "sum_of_lengths", budget)
    at, moving, covers = [], [], [[] for _ in range(len(grid))]
    for start, horizon in zip(grid.starts, steps_of):
        steps = _walk(model, grid, start, horizon, deadline)
        # With a budget, flying[t] says the walk goes on to step t + 1; a cell counts only then.
        flying = [model.new_bool_var("") for _ in range(horizon)] if budget is not None else []
        for earlier, later in pairwise(flying):
            model.add_implication(later, earlier)
        for t, step in enumerate(steps[1:]):
            _check(deadline)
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
    _break_symmetry(model, grid, steps_of, at, moving, budget is not None)
    if budget is not None:
        model.add(sum(sum(flying) for flying in moving) <= budget)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = _check(deadline)
    solver.parameters.num_workers = workers
    status = solver.solve(model)
    if status == cp_model.INFEASIBLE:
        return None
    if status == cp_model.UNKNOWN:
        raise OutOfTimeError
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        raise RuntimeError(f"CP-SAT rejected the model: {solver.status_name(status)}")
    walks = []
    for steps, flying in zip(at, moving):
        walk = [next(cell for cell, var in step.items() if solver.value(var)) for step in steps]
        if budget is not None:
            walk = walk[: 1 + sum(solver.value(v) for v in flying)]
        walks.append(walk)
    return walks


def _walk(model, grid: Grid, start: int, horizon: int, deadline: Deadline) -> list[dict]:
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
