"""Coverage as vehicle routing with OR-Tools, measured against ``improve``: ``python -m uavswarm.bench routing``.

The formulation: one vehicle per UAV, starting on its start cell and ending anywhere (a dummy end
node that every cell reaches at no cost), over the metric closure of the map (an arc costs the
shortest-path moves between two cells), every free cell visited exactly once; the objective is
the longest route (a distance dimension with a global span cost) plus, second, the sum of the
arcs, which is what the lock-step figures follow. The first solution is
``PARALLEL_CHEAPEST_INSERTION`` (it measured better than ``PATH_CHEAPEST_ARC`` on 16x16), then
guided local search until the time limit. The routes are flown like ``improve``'s
(:func:`uavswarm.planners.improve.walks_of`).

It is a benchmark, not a planner, because it measured worse than ``improve`` at every size of the
scale benchmark (README, "At field scale"): the first solutions pile most cells onto one route and
the local search, one cell at a time against the span cost, hardly balances them. The distance
matrix is ``cells^2`` integers, so the benchmark stops at 64x64.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from uavswarm.planners.flight import Walk, fly
from uavswarm.planners.grid import Grid
from uavswarm.planners.improve import walks_of

SIZES = ((16, 3), (32, 8), (64, 16))
SPAN_COST = 100  # the longest route counts this much more than the sum of all arcs


def distance_matrix(grid: Grid) -> np.ndarray:
    """Shortest-path moves between every two free cells (SciPy's breadth-first all pairs)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    n = len(grid)
    rows = [u for u, near in enumerate(grid.neighbours) for _ in near]
    cols = [v for near in grid.neighbours for v in near]
    adjacency = csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n))
    d = shortest_path(adjacency, directed=False, unweighted=True)
    if not np.isfinite(d).all():
        raise ValueError("the routing benchmark takes connected maps only")
    return d.astype(np.int64)


def routing_walks(grid: Grid, seconds: float, strategy: str = "PARALLEL_CHEAPEST_INSERTION") -> list[Walk] | None:
    """The walks of OR-Tools' best routes after ``seconds`` of search, or None without a first solution."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = len(grid)
    matrix = np.zeros((n + 1, n + 1), dtype=np.int64)  # node n: the end, free to reach, never left
    matrix[:n, :n] = distance_matrix(grid)
    manager = pywrapcp.RoutingIndexManager(n + 1, grid.n_uavs, list(grid.starts), [n] * grid.n_uavs)
    routing = pywrapcp.RoutingModel(manager)
    transit = routing.RegisterTransitMatrix(matrix.tolist())  # held in C++: no Python call per arc
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    routing.AddDimension(transit, 0, int(matrix.sum()) + 1, True, "moves")
    routing.GetDimensionOrDie("moves").SetGlobalSpanCostCoefficient(SPAN_COST)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy, strategy)
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(max(1, int(seconds * 1000)))
    solution = routing.SolveWithParameters(params)
    if solution is None:
        return None
    routes = []
    for vehicle in range(grid.n_uavs):
        index, route = routing.Start(vehicle), []
        while not routing.IsEnd(index):
            route.append(manager.IndexToNode(index))
            index = solution.Value(routing.NextVar(index))
        routes.append(route)
    return walks_of(grid, routes)


def bench_routing(args: argparse.Namespace) -> None:
    """OR-Tools routing and ``improve`` on the scale benchmark's maps up to 64x64, with the time limit."""
    from uavswarm.planners.core import make_plan
    from uavswarm.planners.scale import scale_map

    time_limit = float(getattr(args, "time_limit", None) or 60.0)
    print(f"[routing] sizes={','.join(f'{s}x{s}/{n}' for s, n in SIZES)} time_limit={time_limit:g}s "
          "first_solution=PARALLEL_CHEAPEST_INSERTION metaheuristic=GUIDED_LOCAL_SEARCH "
          f"span_cost={SPAN_COST}")  # fmt: skip
    for size, uavs in SIZES:
        layout = scale_map(size, uavs)
        started = time.perf_counter()
        walks = routing_walks(Grid(layout), time_limit)
        seconds = time.perf_counter() - started
        improved = make_plan(layout, "improve", time_limit=time_limit)
        if walks is None:
            routed = "no first solution"
        else:
            flight = fly(Grid(layout), walks)
            routed = f"total {flight.total_actions} makespan {flight.cycles}"
        print(f"[routing] {size}x{size} {uavs:>2} UAVs: OR-Tools {routed} ({seconds:.1f} s); improve total "
              f"{improved.total_actions} makespan {improved.cycles} ({improved.seconds:.1f} s); "
              f"bound {improved.bound}")  # fmt: skip
