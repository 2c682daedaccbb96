"""Planner limits: the time limit in every stage, the size guards, one-line errors for bad input,
and plans unchanged by the speed-ups (figures recorded from the code before them)."""

import importlib.util
import json
import math
import os
import random
import subprocess
import sys
import time
import zlib
from collections import deque
from pathlib import Path

import pytest

from uavswarm.errors import UavswarmError
from uavswarm.plan import MAX_MAP_FILE_BYTES, plan_from_config
from uavswarm.planners import make_plan
from uavswarm.planners.core import MAX_CELL_UAVS, MAX_CELLS
from uavswarm.planners.grid import Deadline, Grid
from uavswarm.task.maps import Map, load_map, make_map

ROOT = Path(__file__).resolve().parent.parent
HAS_ORTOOLS = importlib.util.find_spec("ortools") is not None
needs_ortools = pytest.mark.skipif(not HAS_ORTOOLS, reason="OR-Tools not installed (pip install 'uavswarm[exact]')")
HEURISTICS = ("greedy", "partition", "boustrophedon")
# Far above what the 200x200 runs take (about 3 s together, and a 2 s limit each), so that a
# loaded machine cannot fail them; a planner that ignores the limit takes minutes there.
GENEROUS = 30.0


def field(size: int) -> list[str]:
    """A size x size map with five obstacle blocks: four squares near the quarter points and a bar."""
    rows = [["."] * size for _ in range(size)]
    b = max(2, size // 10)
    blocks = [
        (size // 4, size // 4, b, b),
        (size // 4, 3 * size // 4 - b, b, b),
        (3 * size // 4 - b, size // 4, b, b),
        (3 * size // 4 - b, 3 * size // 4 - b, b, b),
        (size // 2 - 1, size // 3, 2, size // 3),
    ]
    for r0, c0, h, w in blocks:
        for r in range(r0, r0 + h):
            for c in range(c0, c0 + w):
                rows[r][c] = "#"
    return ["".join(row) for row in rows]


def scattered(size: int, seed: int, density: float, starts: list[tuple[int, int]]) -> list[str]:
    """Random obstacles; cells cut off from every start become obstacles too."""
    rng = random.Random(seed)
    free = [[rng.random() >= density or (r, c) in starts for c in range(size)] for r in range(size)]
    seen = set(starts)
    queue = deque(starts)
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((-1, 0), (0, 1), (1, 0), (0, -1)):
            cell = (r + dr, c + dc)
            if 0 <= cell[0] < size and 0 <= cell[1] < size and free[cell[0]][cell[1]] and cell not in seen:
                seen.add(cell)
                queue.append(cell)
    return ["".join("." if (r, c) in seen else "#" for c in range(size)) for r in range(size)]


def crc(actions) -> int:
    return zlib.crc32(json.dumps(actions).encode())


@pytest.fixture(scope="module")
def large():
    return make_map("field200", field(200), 3)


# ---------------------------------------------------------------- the time limit


@pytest.mark.parametrize("planner", HEURISTICS)
def test_heuristics_honour_the_time_limit_on_a_200x200_map(large, planner):
    # each heuristic's first complete plan takes up to 0.9 s alone on the slowest host so far (2 s
    # with the machine loaded twice over, where a 2 s limit failed boustrophedon); partition's
    # whole run takes 5.3 s there, so the limit still stops it on such a host
    started = time.perf_counter()
    plan = make_plan(large, planner, time_limit=5)
    assert time.perf_counter() - started < GENEROUS
    assert plan.covered and plan.invalid_actions == 0
    assert plan.bound <= plan.total_actions


@needs_ortools
def test_optimal_honours_the_time_limit_with_a_complete_plan():
    # the largest field the exact planner takes: building its first model alone outlasts 2 s
    layout = make_map("field36", field(36), 3)
    started = time.perf_counter()
    plan = make_plan(layout, "optimal", time_limit=2)
    assert time.perf_counter() - started < GENEROUS
    assert plan.covered and plan.bound <= plan.total_actions
    assert plan.optimal == (plan.bound == plan.total_actions)


@needs_ortools
def test_a_deadline_in_the_heuristic_stage_leaves_greedy_finished_and_the_lower_bound():
    layout = make_map("field30", field(30), 3)
    plan = make_plan(layout, "optimal", time_limit=1e-9)  # passed before greedy is done
    greedy = make_plan(layout, "greedy")
    assert plan.actions == greedy.actions and plan.covered
    assert plan.bound == greedy.bound and not plan.optimal


def test_a_heuristic_with_no_complete_plan_at_the_deadline_says_so():
    grid = Grid(make_map("field30", field(30), 3))
    from uavswarm.planners.boustrophedon import boustrophedon
    from uavswarm.planners.greedy import greedy
    from uavswarm.planners.grid import OutOfTimeError
    from uavswarm.planners.partition import partition

    for planner in (greedy, boustrophedon, partition):
        with pytest.raises(OutOfTimeError):
            planner(grid, deadline=Deadline(0))
    with pytest.raises(UavswarmError, match=r"planner 'greedy': time_limit=1e-09 s ran out before its first complete"):
        make_plan(make_map("field30", field(30), 3), "greedy", time_limit=1e-9)


def test_partition_stopped_by_the_deadline_returns_its_best_partition_so_far():
    layout = make_map("field100", field(100), 3)
    full = make_plan(layout, "partition")  # about 1 s: 20 partitions toured
    stopped = make_plan(layout, "partition", time_limit=0.5)  # the first one's tours take about 0.05 s
    assert stopped.covered and stopped.total_actions >= full.total_actions


# ---------------------------------------------------------------- bad input: one line each


@pytest.mark.parametrize("time_limit", [0, -1, -0.5, "20", None, True, math.nan, math.inf, -math.inf, [5]])
def test_a_bad_time_limit_is_one_line(time_limit):
    with pytest.raises(UavswarmError, match="time_limit must be a positive number of seconds") as caught:
        make_plan(load_map("5x5"), "greedy", time_limit=time_limit)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("objective", ["energy", None, 3, "Makespan"])
def test_an_unknown_objective_is_one_line(objective):
    with pytest.raises(UavswarmError, match="unknown objective") as caught:
        make_plan(load_map("5x5"), "optimal", objective=objective)
    assert "choose one of total_actions, makespan, sum_of_lengths" in str(caught.value)


def test_more_uavs_than_free_cells_is_one_line():
    layout = make_map("tiny", ["..", "#."], 4)
    with pytest.raises(UavswarmError, match=r"^4 UAVs for map 'tiny', which has only 3 free cell\(s\): use at most 3$"):
        make_plan(layout, "greedy")


def test_too_large_a_map_is_refused_before_any_planning():
    huge = Map("huge", ["." * 1000] * 1001, [(0, 0)])  # unvalidated: make_map would take seconds
    started = time.perf_counter()
    with pytest.raises(UavswarmError, match=r"map 'huge' has 1,001,000 cells, over the limit of 1,000,000"):
        make_plan(huge, "greedy")
    assert time.perf_counter() - started < 5  # refused from the map's size alone
    crowded = Map("crowded", ["." * 1000] * 100, [(0, 0)] * 101)
    with pytest.raises(
        UavswarmError, match=r"100,000 free cells x 101 UAVs = 10,100,000, over the limit of 10,000,000"
    ):
        make_plan(crowded, "greedy")
    assert (MAX_CELLS, MAX_CELL_UAVS) == (1_000_000, 10_000_000)  # as documented in conf/plan.yaml


@needs_ortools
def test_the_exact_planner_refuses_a_map_past_its_model_size_at_once(large):
    started = time.perf_counter()
    message = (
        r"planner 'optimal': map 'field200' \(38,268 free cells, 3 UAV\(s\)\) is too large for the exact search: "
        r"its smallest CP-SAT model for total_actions has [\d,]+ Booleans .* over the limit of 1,000,000 .*"
        r"use planner=improve, stc, greedy, partition or boustrophedon$"
    )
    with pytest.raises(UavswarmError, match=message):
        make_plan(large, "optimal", time_limit=2)
    assert time.perf_counter() - started < GENEROUS  # before the heuristic stage
    with pytest.raises(UavswarmError, match="too large for the exact search"):
        make_plan(make_map("field64", field(64), 1), "optimal")


@needs_ortools
def test_the_model_size_is_counted_exactly():
    from ortools.sat.python import cp_model

    from uavswarm.planners import optimal as exact

    counted = []

    class Counting(cp_model.CpSolver):
        def solve(self, model, *args, **kwargs):
            counted.append(sum(list(v.domain) == [0, 1] for v in model.Proto().variables))
            return cp_model.INFEASIBLE

    class Module:
        CpSolver = Counting
        INFEASIBLE = cp_model.INFEASIBLE

        def __getattr__(self, name):
            return getattr(cp_model, name)

    grid = Grid(make_map("field12", field(12), 2))
    n = grid.n_uavs
    for objective, value in (("total_actions", 140), ("makespan", 70), ("sum_of_lengths", 140)):
        if objective == "total_actions":
            exact._solve(Module(), grid, Deadline(), 1, lengths=[-(-(value - i) // n) for i in range(n)])
        elif objective == "makespan":
            exact._solve(Module(), grid, Deadline(), 1, lengths=[value] * n)
        else:
            exact._solve(Module(), grid, Deadline(), 1, budget=value)
        assert counted.pop() == exact.model_booleans(grid, objective, value)


def test_the_plan_command_checks_sizes_before_building_the_map(tmp_path):
    def config(**map_cfg):
        return {"uavs": 1, "map": {"name": None, "path": None, "grid": None, "starts": None, **map_cfg},
                "planner": {"name": "greedy"}, "objective": "total_actions", "time_limit": 10}  # fmt: skip

    crowded = config(name="5x5", grid=["....."] * 5)
    crowded["uavs"] = 26
    with pytest.raises(UavswarmError, match=r"^26 UAVs for map '5x5', which has only 25 free cell"):
        plan_from_config(crowded)
    sparse = tmp_path / "sparse.txt"
    with sparse.open("wb") as f:
        f.truncate(MAX_MAP_FILE_BYTES + 1)  # a sparse file: refused from its size, unread
    with pytest.raises(UavswarmError, match=r"has 16,000,001 bytes, more than a map of at most 1,000,000 cells takes"):
        plan_from_config(config(path=str(sparse)))
    wide = tmp_path / "wide.txt"
    wide.write_text(("." * 1001 + "\n") * 1000)
    with pytest.raises(UavswarmError, match=r"map 'wide' has 1,001,000 cells, over the limit of 1,000,000"):
        plan_from_config(config(path=str(wide)))


def test_the_plan_command_turns_a_limit_into_one_line_and_exit_2(tmp_path):
    env = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "uavswarm.plan", "map=5x5", "uavs=22", "planner=greedy", f"hydra.run.dir={out}"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "22 UAVs for map '5x5', which has only 21 free cell(s)" in lines[0], proc.stderr
    assert not (out / "plan.json").exists()


# ---------------------------------------------------------------- plans unchanged by the speed-ups

# (map, UAVs, planner) -> (total_actions, zlib.crc32 of the JSON of the actions), recorded from the
# planners before they were made linear in the cells (a full BFS per step, no deadline).
PAPER = {
    ("7x7", 2, "greedy"): (46, 4286465062),
    ("7x7", 2, "partition"): (59, 2974043844),
    ("7x7", 2, "boustrophedon"): (59, 2858663450),
    ("8x8", 3, "greedy"): (77, 213361013),
    ("8x8", 3, "partition"): (84, 2438011399),
    ("8x8", 3, "boustrophedon"): (121, 389984064),
    ("9x9", 1, "greedy"): (70, 372497831),
    ("9x9", 1, "partition"): (70, 372497831),
    ("9x9", 1, "boustrophedon"): (106, 2598460226),
    ("5x5", 3, "optimal"): (25, 3035195431),
    ("6x6", 2, "optimal"): (35, 3594316974),
    ("9x9", 2, "optimal"): (62, 2177080033),
}
GENERATED = {
    ("field40", "greedy"): (1675, 1467434295),
    ("field40", "partition"): (1613, 4248418355),
    ("field40", "boustrophedon"): (1719, 2892791878),
    ("scattered30", "greedy"): (965, 625159955),
    ("scattered30", "partition"): (1105, 1852879826),
    ("scattered30", "boustrophedon"): (1704, 2659691031),
    ("scattered24x5", "greedy"): (672, 3776283077),
    ("scattered24x5", "partition"): (625, 2263958957),
    ("scattered24x5", "boustrophedon"): (1070, 2331557788),
}


def generated(name: str):
    if name == "field40":
        return make_map("field", field(40), 3)
    if name == "scattered30":
        starts = [(0, 0), (29, 29), (0, 29)]
        return make_map("scattered", scattered(30, 7, 0.25, starts), 3, [list(s) for s in starts])
    return make_map("scattered", scattered(24, 11, 0.3, [(12, 12)]), 5, [[12, 12]])


@pytest.mark.parametrize(("name", "n", "planner"), sorted(PAPER))
def test_paper_plans_are_the_ones_recorded_before_the_speed_ups(name, n, planner):
    if planner == "optimal" and not HAS_ORTOOLS:
        pytest.skip("OR-Tools not installed")
    plan = make_plan(load_map(name, n), planner)
    assert (plan.total_actions, crc(plan.actions)) == PAPER[name, n, planner]


@pytest.mark.parametrize(("name", "planner"), sorted(GENERATED))
def test_plans_on_generated_maps_are_the_ones_recorded_before_the_speed_ups(name, planner):
    plan = make_plan(generated(name), planner)
    assert (plan.total_actions, crc(plan.actions)) == GENERATED[name, planner]
