"""Generated maps (``uavswarm.task.generator``): determinism, reachability, density, shapes,
launch kinds, refusals, the command line and ``map=random`` through the planning config."""

import os
import subprocess
import sys
from collections import deque
from pathlib import Path

import pytest

from uavswarm.errors import MapError
from uavswarm.plan import plan_from_config
from uavswarm.task.generator import MapSpec, generate_map
from uavswarm.task.maps import make_map, map_from_config, parse_grid

from conftest import compose_dict

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}


def reachable(grid, starts):
    """The free cells a BFS from ``starts`` reaches (independent of the generator's own search)."""
    seen, queue = set(starts), deque(starts)
    while queue:
        r, c = queue.popleft()
        for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= nr < len(grid) and 0 <= nc < len(grid[0]) and grid[nr][nc] == "." and (nr, nc) not in seen:
                seen.add((nr, nc))
                queue.append((nr, nc))
    return seen


def free(grid):
    return {(r, c) for r, row in enumerate(grid) for c, ch in enumerate(row) if ch == "."}


def longest_run(grid):
    """The longest straight run of obstacles, along a row or a column."""
    lines = list(grid) + ["".join(col) for col in zip(*grid, strict=True)]
    return max(len(run) for line in lines for run in line.split("."))


def test_the_same_spec_gives_the_same_map_and_other_seeds_differ():
    spec = MapSpec(12, 16, 0.2, "mixed", "spread", 3, 7)
    first, again = generate_map(spec), generate_map(MapSpec(12, 16, 0.2, "mixed", "spread", 3, 7))
    assert (first.grid, first.starts) == (again.grid, again.starts)
    others = {tuple(generate_map(MapSpec(12, 16, 0.2, "mixed", "spread", 3, s)).grid) for s in range(8, 13)}
    assert tuple(first.grid) not in others and len(others) == 5
    assert first.name == "rand12x16-mixed-d0.2-s7"


def test_a_known_map_never_changes_across_machines():
    # pinned: only integer draws of random.Random, so this holds on every machine and Python version
    layout = generate_map(MapSpec(6, 8, 0.25, "blocks", "corner", 2, 3))
    assert layout.grid == ["........", ".####...", ".##...##", "......##", "......##", "........"]
    assert layout.starts == [(0, 0), (0, 0)]


@pytest.mark.parametrize("shape", ["cells", "blocks", "walls", "mixed"])
@pytest.mark.parametrize("size", [(6, 6), (7, 9), (10, 8), (20, 32)])
def test_every_free_cell_is_reachable_and_the_density_is_close(shape, size):
    for seed in range(5):
        spec = MapSpec(*size, density=0.25, shape=shape, launch="spread", uavs=3, seed=seed)
        layout = generate_map(spec)
        assert (layout.height, layout.width) == size
        assert reachable(layout.grid, layout.starts) == free(layout.grid)
        obstacles = 1 - layout.free_cells / (size[0] * size[1])
        # at least the placed share; cut-off pockets add at most MAX_LOST_FRACTION of the free cells
        assert round(0.25 * size[0] * size[1]) <= size[0] * size[1] - layout.free_cells
        assert obstacles <= 0.25 + 0.1 * 0.75 + 1e-9


def test_density_zero_is_an_open_map():
    assert generate_map(MapSpec(5, 7, 0, "walls", "anywhere", 2, 1)).grid == ["......."] * 5


def test_each_shape_makes_its_structure():
    def runs(shape):
        return [longest_run(generate_map(MapSpec(24, 24, 0.15, shape, "corner", 1, s)).grid) for s in range(6)]

    assert min(runs("walls")) >= 8  # walls: straight lines at least a third of the map across
    assert max(runs("blocks")) <= 12  # blocks 1-4 cells a side: only touching blocks line up
    cells = generate_map(MapSpec(24, 24, 0.1, "cells", "corner", 1, 0)).grid
    blocks = generate_map(MapSpec(24, 24, 0.1, "blocks", "corner", 1, 0)).grid

    def lonely(grid):  # obstacles with no obstacle beside them
        blocked = {(r, c) for r, row in enumerate(grid) for c, ch in enumerate(row) if ch == "#"}
        return sum(not {(r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)} & blocked for r, c in blocked)

    assert lonely(cells) > 2 * lonely(blocks)


def test_launch_kinds():
    corner = generate_map(MapSpec(10, 12, 0.2, "cells", "corner", 3, 4))
    assert len(set(corner.starts)) == 1 and len(corner.starts) == 3
    (r, c), grid = corner.starts[0], corner.grid
    corners = ((0, 0), (0, 11), (9, 0), (9, 11))
    distance = min(abs(r - cr) + abs(c - cc) for cr, cc in corners)
    assert all(min(abs(fr - cr) + abs(fc - cc) for cr, cc in corners) >= distance for fr, fc in free(grid))
    anywhere = {generate_map(MapSpec(10, 12, 0.2, "cells", "anywhere", 2, s)).starts[0] for s in range(6)}
    assert len(anywhere) > 2  # not always a corner
    for s in range(6):
        assert len(set(generate_map(MapSpec(10, 12, 0.2, "cells", "anywhere", 2, s)).starts)) == 1
        spread = generate_map(MapSpec(10, 12, 0.2, "cells", "spread", 5, s)).starts
        assert len(set(spread)) == 5
    assert len(set(generate_map(MapSpec(2, 2, 0, "cells", "spread", 4, 0)).starts)) == 4  # every cell a start


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"height": 1}, "map.height must be an integer of at least 2, got 1"),
        ({"width": 3.0}, "map.width must be an integer of at least 2, got 3.0"),
        ({"density": 1.0}, "map.density must be in [0, 1)"),
        ({"density": "lots"}, "map.density must be a number in [0, 1), got 'lots'"),
        ({"shape": "circles"}, "unknown map.shape 'circles': use one of cells, blocks, walls, mixed"),
        ({"launch": "roof"}, "unknown map.launch 'roof': use one of corner, anywhere, spread"),
        ({"uavs": 0}, "the number of UAVs must be a positive integer, got 0"),
        ({"seed": -1}, "map.seed must be a non-negative integer, got -1"),
        ({"height": 2048, "width": 1024}, "more than 1048576 cells"),
    ],
)
def test_bad_specs_are_one_clear_line(fields, message):
    values = {"height": 6, "width": 6, **fields}
    with pytest.raises(MapError) as raised:
        MapSpec(**values)
    assert message in str(raised.value) and "\n" not in str(raised.value)


def test_impossible_settings_are_refused():
    with pytest.raises(MapError, match=r"map.density=0.9 leaves 4 free cell\(s\) of 36 for 5 UAV\(s\): lower it"):
        generate_map(MapSpec(6, 6, 0.9, "cells", "spread", 5, 0))
    with pytest.raises(MapError, match=r"no connected free region of 14 cells in 16 attempts \(largest 11\)"):
        generate_map(MapSpec(6, 6, 0.6, "cells", "spread", 14, 0))


def generator(*args):
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.task.generator", *args],
        cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=60,
    )  # fmt: skip


def test_the_command_prints_a_map_file_and_its_starts(tmp_path):
    args = ["--height", "12", "--width", "16", "--density", "0.2", "--shape", "blocks", "--uavs", "3", "--seed", "7"]
    done = generator(*args, "--launch", "spread", "--out", str(tmp_path / "m.txt"))
    assert done.returncode == 0, done.stderr
    expected = generate_map(MapSpec(12, 16, 0.2, "blocks", "spread", 3, 7))
    rows = parse_grid((tmp_path / "m.txt").read_text())
    assert rows == expected.grid
    starts = "[" + ",".join(f"[{r},{c}]" for r, c in expected.starts) + "]"
    assert f"starts: {starts}" in done.stdout
    assert make_map("m", rows, 3, expected.starts).starts == expected.starts  # map=file takes it back
    printed = generator(*args)
    assert printed.stdout.splitlines()[:12] == generate_map(MapSpec(12, 16, 0.2, "blocks", "corner", 3, 7)).grid


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--height", "1", "--width", "5"], "error: map.height must be an integer of at least 2, got 1"),
        (["--height", "x", "--width", "5"], "error: argument --height: invalid int value: 'x'"),
        (["--height", "5", "--width", "5", "--shape", "round"], "error: unknown map.shape 'round'"),
    ],
)
def test_the_command_refuses_bad_input_in_one_line(args, message):
    done = generator(*args)
    assert done.returncode == 2 and done.stdout == ""
    assert len(done.stderr.splitlines()) == 1 and done.stderr.startswith(message)


def test_map_random_plans_through_the_plan_config():
    overrides = ["map=random", "map.height=12", "map.width=16", "map.density=0.2", "map.shape=blocks", "map.seed=3"]
    values = compose_dict([*overrides, "uavs=3", "planner=greedy"], config_name="plan")
    plan = plan_from_config(values)
    expected = generate_map(MapSpec(12, 16, 0.2, "blocks", "corner", 3, 3))
    assert plan.map.name == "rand12x16-blocks-d0.2-s3" == expected.name
    assert (plan.map.grid, plan.map.starts) == (expected.grid, expected.starts)
    assert plan.covered and len(plan.actions) == 3


def test_map_random_refuses_unknown_keys_and_given_starts():
    options = {"kind": "random", "height": 6, "width": 6}
    with pytest.raises(MapError, match=r"unknown key\(s\) in map: colour \(map=random takes height, width"):
        map_from_config(None, None, None, 1, None, {**options, "colour": "red"})
    with pytest.raises(MapError, match=r"map\.starts must be null"):
        map_from_config(None, None, None, 1, [[0, 0]], options)
    with pytest.raises(MapError, match=r"needs map\.height and map\.width"):
        map_from_config(None, None, None, 1, None, {"kind": "random"})
    assert map_from_config("mine", None, None, 2, None, options).name == "mine"
