"""The environment's guards: its move table against an independent per-cell computation, range
checks of action codes (in the environment and in replay), size limits before allocation, and
networks.pt files whose declared sizes do not match their tensors."""

import subprocess
import sys

import pytest
import torch

from uavswarm.errors import UavswarmError
from uavswarm.rl.nets import SeedBatchedMLP, SwarmQNetwork, load_swarm, save_swarm
from uavswarm.task.env import MAX_CELLS, CoverageEnv
from uavswarm.task.maps import MAX_MAP_CELLS, MOVES, load_map, make_map
from uavswarm.task.replay import replay

# obstacles at the borders, in the interior and in a corner (7 x 11, all free cells connected)
GRID = ["..#........", "......##...", "#.#........", "....#...#..", "..........#", ".##.....#..", "..........."]


@pytest.mark.parametrize("hover", [False, True])
def test_the_move_table_equals_a_per_cell_computation(hover):
    free = {(r, c) for r, row in enumerate(GRID) for c, ch in enumerate(row) if ch == "."}
    env = CoverageEnv(GRID, 1, (1,), hover=hover)
    for cell in range(7 * 11):
        r, c = divmod(cell, 11)
        for a in range(env.n_actions):
            dr, dc = MOVES[a]
            ok = (r, c) in free and (r + dr, c + dc) in free
            assert bool(env._valid[cell, a]) == ok
            assert int(env._next_cell[cell, a]) == ((r + dr) * 11 + c + dc if ok else cell)


@pytest.mark.parametrize("code", [-1, -3, 4, 9])
def test_an_action_code_out_of_range_is_refused_by_the_environment(code):
    env = CoverageEnv(load_map("5x5").grid, 2, (2,))
    td = env.reset()
    td.set(("agents", "action"), torch.tensor([[0, 1], [2, code]]))
    with pytest.raises(UavswarmError, match=f"UAV 1 of replica 1, cycle 0: action {code} is not a move"):
        env.step(td)


def test_replay_refuses_codes_that_would_wrap_around():
    layout = load_map("5x5", 1)
    assert replay(layout, [[1, 1, 2]]).total_actions == 3
    with pytest.raises(UavswarmError, match=r"UAV 0, step 0: action -3 is not a move"):
        replay(layout, [[-3, -3, -2]])
    with pytest.raises(UavswarmError, match=r"UAV 0, step 1: action 7 is not a move"):
        replay(layout, [[1, 7]])
    with pytest.raises(UavswarmError, match=r"action True is not a move"):
        replay(layout, [[True]])


def test_maps_and_batches_past_the_limits_are_refused_before_allocating():
    side = int(MAX_CELLS**0.5) + 1
    with pytest.raises(UavswarmError, match=f"the environment takes at most {MAX_CELLS}"):
        CoverageEnv(["." * side] * side, 1, (1,))
    with pytest.raises(UavswarmError, match="GiB of observations"):
        CoverageEnv(["." * 256] * 256, 100, (64,))
    with pytest.raises(UavswarmError, match=f"maps have at most {MAX_MAP_CELLS}"):
        make_map("huge", ["." * 2000] * 1000)


def test_networks_whose_declared_sizes_do_not_match_their_tensors_are_refused(tmp_path):
    qnet = SwarmQNetwork(SeedBatchedMLP([0, 1], [12, 8, 4]), 2)
    save_swarm(qnet, tmp_path / "n.pt")
    loaded, meta = load_swarm(tmp_path / "n.pt")
    assert meta["sizes"] == [12, 8, 4]
    assert all(torch.equal(a, b) for a, b in zip(loaded.parameters(), qnet.parameters()))
    saved = torch.load(tmp_path / "n.pt", weights_only=True)
    saved["sizes"] = [12, 10**9, 4]  # would ask for 48 GB
    torch.save(saved, tmp_path / "crafted.pt")
    with pytest.raises(UavswarmError, match="do not match the layer sizes it declares"):
        load_swarm(tmp_path / "crafted.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(UavswarmError, match="not a networks file"):
        load_swarm(tmp_path / "junk.pt")


def test_bench_refuses_zero_threads():
    proc = subprocess.run(
        [sys.executable, "-m", "uavswarm.bench", "env", "--threads", "0"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2 and "--threads must be at least 1, got 0" in proc.stderr
