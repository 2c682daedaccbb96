"""Running a planner by name: validation, timing, the flown figures and the proof status."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from uavswarm.errors import UavswarmError
from uavswarm.planners.bounds import Bounds
from uavswarm.planners.boustrophedon import boustrophedon
from uavswarm.planners.flight import OBJECTIVES, Walk, fly, objective_value
from uavswarm.planners.greedy import greedy
from uavswarm.planners.grid import Grid
from uavswarm.planners.optimal import optimal
from uavswarm.planners.partition import partition
from uavswarm.task.maps import Map


@dataclass(frozen=True)
class Plan:
    """A flight plan and its figures under the paper's lock-step semantics.

    Attributes:
        map: the map, its starts giving the number of UAVs.
        planner: the planner's name.
        objective: the figure ``optimal`` and ``bound`` refer to (one of ``OBJECTIVES``).
        actions: one list of action codes per UAV (``uavswarm.task.replay`` format).
        total_actions: the paper's metric.
        cycles: lock-step cycles, the last possibly partial (the makespan).
        sum_path_lengths: per UAV the actions up to its last move onto a new cell, summed.
        covered: whether the plan covers every free cell.
        invalid_actions: actions that leave a UAV in place (only a walled-in UAV has them).
        optimal: whether the plan's objective value is proven minimal.
        bound: the best proven lower bound on the objective.
        seconds: planning wall-clock time.
    """

    map: Map
    planner: str
    objective: str
    actions: list[list[int]]
    total_actions: int
    cycles: int
    sum_path_lengths: int
    covered: bool
    invalid_actions: int
    optimal: bool
    bound: int
    seconds: float

    @property
    def value(self) -> int:
        """The plan's figure under its objective."""
        return objective_value(self, self.objective)


@dataclass(frozen=True)
class _Planner:
    # (grid, objective, time_limit, options) -> walks and a proven bound (None: none proven)
    run: Callable[[Grid, str, float, dict], tuple[list[Walk], int | None]]
    options: tuple[str, ...]  # the planner's options, all positive integers


PLANNERS: dict[str, _Planner] = {
    "optimal": _Planner(lambda grid, objective, limit, o: optimal(grid, objective, limit, **o), ("workers",)),
    "greedy": _Planner(lambda grid, objective, limit, o: (greedy(grid), None), ()),
    "partition": _Planner(lambda grid, objective, limit, o: (partition(grid, **o), None), ("iterations",)),
    "boustrophedon": _Planner(lambda grid, objective, limit, o: (boustrophedon(grid), None), ()),
}


def make_plan(
    layout: Map, planner: str = "optimal", objective: str = "total_actions", time_limit: float = 600.0, **options: int
) -> Plan:
    """Plan complete coverage of ``layout`` with one UAV per start.

    Args:
        layout: a validated map (``uavswarm.task.maps``).
        planner: ``optimal``, ``greedy``, ``partition`` or ``boustrophedon``.
        objective: what ``optimal`` minimises and ``bound`` refers to: ``total_actions`` (the
            paper's metric), ``makespan`` (cycles) or ``sum_of_lengths`` (UAVs may stop early).
        time_limit: seconds the optimal planner may search before returning its best plan.
        options: the planner's own: ``workers`` (optimal: CP-SAT threads, default 1),
            ``iterations`` (partition: balancing rounds, default 200).

    Raises:
        UavswarmError: unknown planner, objective or option, a bad value, or a map that cannot
            be covered.
    """
    if not isinstance(planner, str) or planner not in PLANNERS:
        raise UavswarmError(f"unknown planner {planner!r}: choose one of {', '.join(PLANNERS)}")
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise UavswarmError(f"unknown objective {objective!r}: choose one of {', '.join(OBJECTIVES)}")
    if isinstance(time_limit, bool) or not isinstance(time_limit, int | float) or not time_limit > 0:
        raise UavswarmError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
    spec = PLANNERS[planner]
    for key, value in options.items():
        if key not in spec.options:
            allowed = ", ".join(spec.options) or "none"
            raise UavswarmError(f"planner {planner!r} has no option {key!r} (its options: {allowed})")
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise UavswarmError(f"{planner}: {key} must be a positive integer, got {value!r}")
    started = time.perf_counter()
    grid = Grid(layout)
    walks, proven = spec.run(grid, objective, float(time_limit), options)
    flight = fly(grid, walks)
    bound = proven if proven is not None else Bounds(grid).lower_bound(objective)
    seconds = time.perf_counter() - started
    return Plan(
        map=layout,
        planner=planner,
        objective=objective,
        actions=flight.actions,
        total_actions=flight.total_actions,
        cycles=flight.cycles,
        sum_path_lengths=flight.sum_path_lengths,
        covered=flight.covered,
        invalid_actions=flight.invalid_actions,
        optimal=flight.covered and objective_value(flight, objective) <= bound,
        bound=bound,
        seconds=seconds,
    )
