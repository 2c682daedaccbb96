"""Running a planner by name: validation, size limits, the time limit, timing, the flown figures
and the proof status.

Limits, each refused with one :class:`~uavswarm.errors.UavswarmError` line before anything is
allocated for the plan:

* ``MAX_CELLS`` cells (rows x columns, obstacles included) for any planner: the heuristics keep a
  few objects per cell (about 1 KB each, with the plan) and take seconds per 100,000 cells;
* ``MAX_CELL_UAVS`` free cells x UAVs: the bounds and the partition keep a distance per cell and UAV;
* no more UAVs than free cells;
* the exact planner's own model-size guard (:data:`uavswarm.planners.optimal.MAX_MODEL_BOOLEANS`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from uavswarm.errors import UavswarmError
from uavswarm.planners.bounds import Bounds
from uavswarm.planners.boustrophedon import boustrophedon
from uavswarm.planners.flight import OBJECTIVES, Walk, fly, objective_value
from uavswarm.planners.greedy import greedy
from uavswarm.planners.grid import Deadline, Grid, OutOfTimeError
from uavswarm.planners.optimal import optimal
from uavswarm.planners.partition import partition
from uavswarm.planners.stc import darp_stc, stc
from uavswarm.task.maps import Map

# The largest map any planner takes, in cells (rows x columns): 1000x1000.
MAX_CELLS = 1_000_000
# The most free cells x UAVs: ten UAVs on a million cells, or a thousand on 10,000.
MAX_CELL_UAVS = 10_000_000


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
        details: planner-specific figures, plain JSON values (``policy``: ``fallback_moves``,
            ``flights``, ``greedy_total_actions``, ``checkpoint``, ``load_seconds``; ``improve``:
            its own); empty for the others.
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
    details: dict = field(default_factory=dict)

    @property
    def value(self) -> int:
        """The plan's figure under its objective."""
        return objective_value(self, self.objective)

    @property
    def gap(self) -> float | None:
        """How far the plan may be from the optimum: ``value / bound - 1`` (0 when proven optimal;
        None without a positive bound or for a plan that does not cover the map)."""
        if not self.covered or not self.bound:
            return None
        return self.value / self.bound - 1.0


@dataclass(frozen=True)
class _Planner:
    # (grid, objective, deadline, options) -> walks, a proven bound (None: none proven) and the
    # plan's details (planner-specific figures, plain JSON values)
    run: Callable[[Grid, str, Deadline, dict], tuple[list[Walk], int | None, dict]]
    options: dict[str, str]  # option -> its kind: "positive" or "count" integer, or "path"


def _policy(grid: Grid, objective: str, deadline: Deadline, options: dict) -> tuple[list[Walk], None, dict]:
    from uavswarm.planners.policy import policy  # torch loads only for this planner

    walks, details = policy(grid, deadline, objective=objective, **options)
    return walks, None, details


def _improve(grid: Grid, objective: str, deadline: Deadline, options: dict) -> tuple[list[Walk], int | None, dict]:
    from uavswarm.planners.improve import improve

    return improve(grid, deadline, objective, **options)


PLANNERS: dict[str, _Planner] = {
    "optimal": _Planner(
        lambda grid, objective, deadline, o: (*optimal(grid, objective, deadline, **o), {}), {"workers": "positive"}
    ),
    "greedy": _Planner(lambda grid, objective, deadline, o: (greedy(grid, deadline), None, {}), {}),
    "partition": _Planner(
        lambda grid, objective, deadline, o: (partition(grid, deadline=deadline, **o), None, {}),
        {"iterations": "positive"},
    ),
    "boustrophedon": _Planner(lambda grid, objective, deadline, o: (boustrophedon(grid, deadline), None, {}), {}),
    "policy": _Planner(
        _policy,
        {
            "checkpoint": "path",
            "rollouts": "count",
            "seed": "count",
            "endgame": "flag",
            "opening": "count",
            "polish": "count",
        },
    ),
    "improve": _Planner(_improve, {"kicks": "count", "seed": "count", "prove": "flag"}),
    "stc": _Planner(lambda grid, objective, deadline, o: (stc(grid, deadline), None, {}), {}),
    "darp": _Planner(
        lambda grid, objective, deadline, o: (darp_stc(grid, deadline=deadline, **o), None, {}),
        {"iterations": "positive"},
    ),
}
# The planners the baselines and the planner benchmark compare by default: the exact one and the
# three heuristics that came first; stc, darp and improve are added by name (the scale benchmark
# runs them all; baselines --planners), the learned one needs a checkpoint.
CLASSICAL = ("optimal", "greedy", "partition", "boustrophedon")


def _check_option(planner: str, key: str, kind: str, value) -> None:
    if kind == "path":
        if not isinstance(value, str):
            raise UavswarmError(f"{planner}: {key} must be a file path, got {value!r}")
        return
    if kind == "flag":
        if not isinstance(value, bool):
            raise UavswarmError(f"{planner}: {key} must be true or false, got {value!r}")
        return
    least = 1 if kind == "positive" else 0
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        what = "a positive integer" if least else "a non-negative integer"
        raise UavswarmError(f"{planner}: {key} must be {what}, got {value!r}")


def check_size(name: str, cells: int, free_cells: int, uavs: int) -> None:
    """Refuse a map of ``cells`` cells (``free_cells`` of them free) for ``uavs`` UAVs past the
    limits above, with one line saying the size and the limit.

    Raises:
        UavswarmError: over ``MAX_CELLS`` or ``MAX_CELL_UAVS``, or more UAVs than free cells.
    """
    if cells > MAX_CELLS:
        raise UavswarmError(
            f"map {name!r} has {cells:,} cells, over the limit of {MAX_CELLS:,} (1000x1000) for planning"
        )
    if uavs > free_cells:
        raise UavswarmError(
            f"{uavs:,} UAVs for map {name!r}, which has only {free_cells:,} free cell(s): use at most {free_cells:,}"
        )
    if free_cells * uavs > MAX_CELL_UAVS:
        raise UavswarmError(
            f"map {name!r}: {free_cells:,} free cells x {uavs:,} UAVs = {free_cells * uavs:,}, over the limit of "
            f"{MAX_CELL_UAVS:,} for planning: use fewer UAVs or a smaller map"
        )


def make_plan(
    layout: Map, planner: str = "optimal", objective: str = "total_actions", time_limit: float = 600.0, **options: int
) -> Plan:
    """Plan complete coverage of ``layout`` with one UAV per start.

    Args:
        layout: a validated map (``uavswarm.task.maps``).
        planner: ``optimal``, ``greedy``, ``partition``, ``boustrophedon``, ``stc`` (spanning-tree
            coverage split among the UAVs), ``darp`` (DARP+STC), ``improve`` (route local search,
            :mod:`uavswarm.planners.improve`) or ``policy`` (the generalist policy,
            :mod:`uavswarm.planners.policy`).
        objective: what ``optimal`` minimises and ``bound`` refers to: ``total_actions`` (the
            paper's metric), ``makespan`` (cycles) or ``sum_of_lengths`` (UAVs may stop early).
        time_limit: seconds for the whole run, every stage of every planner. ``optimal`` returns
            its best plan and proven bound when it runs out (greedy, the first stage, is always
            finished); ``partition`` and ``boustrophedon`` return their best complete plan so far;
            a heuristic with no complete plan yet (greedy alone, or the first partition's tours,
            or the sweep by rows) raises. Building the cell graph, the lower bound and flying the
            plan are not interrupted (linear in the cells).
        options: the planner's own: ``workers`` (optimal: CP-SAT threads, default 1),
            ``iterations`` (partition, darp: balancing rounds, default 200), ``checkpoint``,
            ``rollouts``, ``seed``, ``endgame``, ``opening`` and ``polish`` (policy: the weights,
            default the shipped ones; sampled flights of the search, default 0; their random
            stream; the search's exact endgame, default True; the openings it flies first, default
            256, 0 none; the kicks of the route local search from its best flight, default 0:
            none); ``kicks``, ``seed`` and ``prove`` (improve: rounds of its iterated local search,
            default 1000; their random stream, default 0; its exact stage, default True).

    Raises:
        UavswarmError: unknown planner, objective or option, a bad value, a map that cannot be
            covered, a map past the size limits (:func:`check_size`; for ``optimal`` also its
            model-size guard), or a heuristic that ran out of time before a complete plan.
    """
    if not isinstance(planner, str) or planner not in PLANNERS:
        raise UavswarmError(f"unknown planner {planner!r}: choose one of {', '.join(PLANNERS)}")
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise UavswarmError(f"unknown objective {objective!r}: choose one of {', '.join(OBJECTIVES)}")
    if (
        isinstance(time_limit, bool)
        or not isinstance(time_limit, int | float)
        or not math.isfinite(time_limit)
        or not time_limit > 0
    ):
        raise UavswarmError(f"time_limit must be a positive number of seconds (finite), got {time_limit!r}")
    spec = PLANNERS[planner]
    for key, value in options.items():
        if key not in spec.options:
            allowed = ", ".join(spec.options) or "none"
            raise UavswarmError(f"planner {planner!r} has no option {key!r} (its options: {allowed})")
        _check_option(planner, key, spec.options[key], value)
    check_size(layout.name, layout.height * layout.width, layout.free_cells, len(layout.starts))
    started = time.perf_counter()
    deadline = Deadline(float(time_limit))
    grid = Grid(layout)
    try:
        walks, proven, details = spec.run(grid, objective, deadline, options)
    except OutOfTimeError as stopped:
        detail = f" ({stopped})" if str(stopped) else ""
        raise UavswarmError(
            f"planner {planner!r}: time_limit={time_limit:g} s ran out before its first complete plan{detail}: "
            "raise time_limit"
        ) from None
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
        details=details,
    )
