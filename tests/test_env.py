"""CoverageEnv: specs, every reward rule, mid-cycle completion, resets, and equality with an
independent plain-Python implementation of the episode semantics of docs/reproduction.md."""

import zlib
from collections import deque

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from uavswarm.task.env import CoverageEnv
from uavswarm.task.maps import PAPER_MAPS, load_map

NEW, REV, INV = 29.40, -31.66, -45.44
N, E, S_, W = 0, 1, 2, 3


def step(env, td, actions):
    td.set(("agents", "action"), torch.as_tensor(actions).reshape(env.batch_size[0], env.n_uavs))
    return env.step(td)["next"]


def rewards(out):
    return out["agents", "reward"].squeeze(-1)


# ---------------------------------------------------------------- specs


@pytest.mark.parametrize("name", PAPER_MAPS)
@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("S", [1, 5])
def test_check_env_specs_passes(name, n, S):
    env = CoverageEnv(load_map(name).grid, n, (S,), solo_observation=True)
    check_env_specs(env, seed=0)


def test_check_env_specs_with_options():
    grid = load_map("6x6").grid
    check_env_specs(CoverageEnv(grid, 2, (3,), own_position_plane=True, hover=True), seed=0)
    check_env_specs(CoverageEnv(grid, 3, (2,), per_uav_steps=True, position_trail=True), seed=0)


def test_observation_layout():
    env = CoverageEnv(load_map("5x5").grid, 2, (1,), own_position_plane=True, starts=[[0, 0], [4, 4]])
    td = env.reset()
    obs = td["agents", "observation"]
    assert obs.shape == (1, 2, 4, 5, 5)
    free = torch.tensor([[c == "." for c in row] for row in load_map("5x5").grid]).float()
    assert torch.equal(obs[0, 0, 0], free)  # map plane, 1 = free
    assert obs[0, 0, 1].sum() == 2 and obs[0, 0, 1, 0, 0] == 1 and obs[0, 0, 1, 4, 4] == 1  # visited
    assert torch.equal(obs[0, 0, 2], obs[0, 1, 2])  # positions plane shared by every UAV
    assert obs[0, 0, 3, 0, 0] == 1 and obs[0, 0, 3].sum() == 1  # own plane: UAV 0 only
    assert obs[0, 1, 3, 4, 4] == 1 and obs[0, 1, 3].sum() == 1
    assert td["agents", "position"].tolist() == [[[0, 0], [4, 4]]]
    # (0,0): north and west leave the map, east and south are free
    assert td["agents", "action_mask"][0, 0].tolist() == [False, True, True, False]
    assert td["agents", "action_mask"][0, 1].tolist() == [True, False, False, True]


# ---------------------------------------------------------------- rewards


def test_new_cell_reward_uses_u_of_the_snapshot_counting_obstacles_in_the_first_cycle():
    env = CoverageEnv(load_map("5x5").grid, 1, (1,))
    td = env.reset()
    out = step(env, td, [E])
    # U = 25 cells - 1 visited (obstacles still unmarked in the first cycle)
    assert rewards(out).item() == pytest.approx(NEW * (1 + 5 / 24))
    out = step(env, out, [E])
    # obstacles now marked: U = 21 free - 2 visited
    assert rewards(out).item() == pytest.approx(NEW * (1 + 5 / 19))


def test_without_obstacle_marking_u_counts_free_cells_only():
    env = CoverageEnv(load_map("5x5").grid, 1, (1,), mark_obstacles=False)
    out = step(env, env.reset(), [E])
    assert rewards(out).item() == pytest.approx(NEW * (1 + 5 / 20))
    assert out["agents", "observation"][0, 0, 1].sum() == 2  # obstacles never in the visited plane


def test_obstacles_appear_in_the_visited_plane_after_the_first_cycle():
    env = CoverageEnv(load_map("5x5").grid, 1, (1,))
    td = env.reset()
    assert td["agents", "observation"][0, 0, 1].sum() == 1
    out = step(env, td, [E])
    assert out["agents", "observation"][0, 0, 1].sum() == 2 + 4


def test_revisit_penalty_grows_with_each_revisit_and_survives_resets():
    env = CoverageEnv(load_map("5x5").grid, 1, (1,))
    td = env.reset()
    td = step(env, td, [E])
    out = step(env, td, [W])  # back to (0,0): first revisit
    assert rewards(out).item() == pytest.approx(REV - 1 / 25)
    out = step(env, out, [E])  # (0,1) again: second revisit
    assert rewards(out).item() == pytest.approx(REV - 2 / 25)
    td = env.reset()
    out = step(env, step(env, td, [E]), [W])
    assert rewards(out).item() == pytest.approx(REV - 3 / 25)


def test_invalid_action_is_penalised_counted_and_leaves_the_uav_in_place():
    env = CoverageEnv(load_map("5x5").grid, 1, (1,))
    td = env.reset()
    out = step(env, td, [N])
    assert rewards(out).item() == pytest.approx(INV)
    assert out["agents", "position"].tolist() == [[[0, 0]]]
    assert out["total_actions"].item() == 1 and out["invalid_actions"].item() == 1
    out = step(env, step(env, out, [S_]), [E])  # (1,0) -> east is the obstacle (1,1)
    assert rewards(out).item() == pytest.approx(INV)
    assert out["agents", "position"].tolist() == [[[1, 0]]]
    assert out["total_actions"].item() == 3 and out["invalid_actions"].item() == 2


def test_reward_values_are_options():
    env = CoverageEnv(["...."], 1, (1,), new_cell_reward=1.0, revisit_reward=-2.0, invalid_reward=-3.0)
    td = env.reset()
    out = step(env, td, [E])
    assert rewards(out).item() == pytest.approx(1.0 * (1 + 4 / 3))
    assert rewards(step(env, out, [N])).item() == -3.0


def test_coverage_reward_charges_every_action_and_pays_each_cell_once():
    env = CoverageEnv(load_map("5x5").grid, 2, (1,), reward="coverage", step_cost=1.0, coverage_bonus=3.0)
    out = step(env, env.reset(), [E, E])  # both enter (0,1): only UAV 0 covers it
    assert rewards(out).tolist()[0] == [2.0, -1.0]
    out = step(env, out, [N, E])  # invalid, and a new cell
    assert rewards(out).tolist()[0] == [-1.0, 2.0]


def test_two_uavs_entering_the_same_new_cell_both_get_the_new_cell_reward():
    env = CoverageEnv(load_map("5x5").grid, 2, (1,))
    out = step(env, env.reset(), [E, E])
    assert rewards(out).tolist()[0] == pytest.approx([NEW * (1 + 5 / 24)] * 2)


def test_sequential_switch_lets_the_second_uav_see_the_first_move():
    env = CoverageEnv(load_map("5x5").grid, 2, (1,), sequential=True)
    out = step(env, env.reset(), [E, E])
    assert rewards(out).tolist()[0] == pytest.approx([NEW * (1 + 5 / 24), REV - 1 / 25])


def test_coverage_completing_mid_cycle_stops_the_later_uavs():
    env = CoverageEnv(["..."], 3, (1,))
    out = step(env, env.reset(), [E, E, N])
    assert not out["done"].item()
    out = step(env, out, [E, W, E])  # UAV 0 reaches (0,2) and completes coverage
    assert out["terminated"].item() and out["done"].item()
    assert out["total_actions"].item() == 4  # 3 + 1: UAVs 1 and 2 did not act
    assert rewards(out)[0, 1:].tolist() == [0.0, 0.0]
    assert out["agents", "position"][0].tolist() == [[0, 2], [0, 1], [0, 0]]
    assert out["agents", "acted"][0].tolist() == [True, False, False]
    assert out["agents", "completes"][0].tolist() == [True, False, False]
    assert out["coverage"].item() == 1.0


def test_hover_stays_and_counts_as_a_revisit():
    env = CoverageEnv(["..."], 1, (1,), hover=True)
    td = env.reset()
    assert td["agents", "action_mask"].shape[-1] == 5
    out = step(env, td, [4])
    assert out["agents", "position"].tolist() == [[[0, 0]]]
    assert rewards(out).item() == pytest.approx(REV - 1 / 3)


def test_flight_budget_truncates():
    env = CoverageEnv(load_map("5x5").grid, 1, (1,), max_cycles=3)
    td = env.reset()
    for k in range(3):
        td = step(env, td, [N])
        assert td["truncated"].item() == (k == 2)
    assert td["done"].item() and not td["terminated"].item()


# ---------------------------------------------------------------- batching and resets


def test_partial_reset_leaves_other_replicas_untouched():
    env = CoverageEnv(load_map("5x5").grid, 2, (3,))
    td = env.reset()
    td = step(env, td, [[E, S_], [S_, S_], [E, E]])
    before = td.clone()
    td.set("_reset", torch.tensor([[False], [True], [False]]))
    after = env.reset(td)
    for key in ["visited", "total_actions", ("agents", "position"), ("agents", "observation")]:
        assert torch.equal(after[key][0], before[key][0])
        assert torch.equal(after[key][2], before[key][2])
    assert after["total_actions"][1].item() == 0
    assert after["agents", "position"][1].tolist() == [[0, 0], [0, 0]]
    assert after["visited"][1].sum() == 1


def test_replicas_are_independent():
    grid = load_map("6x6").grid
    g = torch.Generator().manual_seed(1)
    acts = torch.randint(0, 4, (40, 4, 2), generator=g)
    batched = CoverageEnv(grid, 2, (4,))
    single = CoverageEnv(grid, 2, (1,))
    tb, ts = batched.reset(), single.reset()
    for k in range(40):
        tb = step(batched, tb, acts[k])
        ts = step(single, ts, acts[k, 2:3])
        assert torch.equal(tb["agents", "observation"][2:3], ts["agents", "observation"])
        assert torch.equal(rewards(tb)[2:3], rewards(ts))


def test_per_uav_steps_match_cycle_steps():
    grid = load_map("7x7").grid
    g = torch.Generator().manual_seed(2)
    acts = torch.randint(0, 4, (60, 2, 3), generator=g)
    cyc = CoverageEnv(grid, 3, (2,), position_trail=True)
    per = CoverageEnv(grid, 3, (2,), position_trail=True, per_uav_steps=True)
    tc, tp = cyc.reset(), per.reset()
    snapshot = tp["agents", "observation"].clone()
    for k in range(60):
        tc = step(cyc, tc, acts[k])
        got = torch.zeros(2, 3)
        for i in range(3):
            tp = step(per, tp, acts[k])
            got[:, i] = rewards(tp)[:, i]
            if i < 2:  # mid-cycle the observation stays the cycle-start snapshot
                assert torch.equal(tp["agents", "observation"], snapshot)
                assert not tp["done"].any()
        snapshot = tp["agents", "observation"].clone()
        assert torch.equal(got, rewards(tc))
        for key in ["done", "total_actions", ("agents", "observation"), ("agents", "position")]:
            assert torch.equal(tp[key], tc[key]), key
        if tc["done"].any():
            break


def test_step_and_maybe_reset_restarts_finished_replicas():
    env = CoverageEnv(["..."], 1, (2,))
    td = env.reset()
    td.set(("agents", "action"), torch.tensor([[E], [W]]))
    out, nxt = env.step_and_maybe_reset(td)
    td = nxt
    td.set(("agents", "action"), torch.tensor([[E], [W]]))
    out, nxt = env.step_and_maybe_reset(td)
    assert out["next", "terminated"].tolist() == [[True], [False]]
    assert nxt["total_actions"].tolist() == [[0], [2]]
    assert nxt["agents", "position"].tolist() == [[[0, 0]], [[0, 0]]]


# ---------------------------------------------------------------- the solo next state and the trail


def test_solo_observation_applies_only_that_uavs_move_to_the_snapshot():
    env = CoverageEnv(load_map("5x5").grid, 2, (1,), solo_observation=True)
    out = step(env, env.reset(), [E, S_])
    solo = out["agents", "solo_observation"][0]
    # UAV 0's view: start (0,0) cleared in the positions plane, (0,1) set; UAV 1's move absent
    assert solo[0, 2].nonzero().tolist() == [[0, 1]]
    assert solo[0, 1].nonzero().tolist() == [[0, 0], [0, 1]]
    assert solo[1, 2].nonzero().tolist() == [[1, 0]]
    assert solo[1, 1].nonzero().tolist() == [[0, 0], [1, 0]]
    # the true state has both moves
    assert out["agents", "observation"][0, 0, 2].nonzero().tolist() == [[0, 1], [1, 0]]


def test_position_trail_keeps_old_positions_with_two_uavs():
    env = CoverageEnv(load_map("5x5").grid, 2, (1,), position_trail=True)
    out = step(env, env.reset(), [E, S_])
    out = step(env, out, [E, S_])
    plane = out["agents", "observation"][0, 0, 2]
    # OR of (snapshot - own old + own new): each UAV's old cell survives in the other's view;
    # (0,0) went because both UAVs left it in the same cycle
    assert plane.nonzero().tolist() == [[0, 1], [0, 2], [1, 0], [2, 0]]
    single = CoverageEnv(load_map("5x5").grid, 1, (1,), position_trail=True)
    out = step(single, step(single, single.reset(), [E]), [E])
    assert out["agents", "observation"][0, 0, 2].nonzero().tolist() == [[0, 2]]  # one UAV: no trail


# ---------------------------------------------------------------- an independent implementation


class ReferenceEnv:
    """the episode semantics of docs/reproduction.md in plain Python, one replica, written from the text."""

    def __init__(self, grid, n, trail=False):
        self.grid, self.n, self.trail = grid, n, trail
        self.H, self.W = len(grid), len(grid[0])
        self.free = {(r, c) for r in range(self.H) for c in range(self.W) if grid[r][c] == "."}
        self.revisits = [0] * n
        self.reset()

    def reset(self):
        self.pos = [(0, 0)] * self.n
        self.visited = {(0, 0)}
        self.pos_plane = {(0, 0)}
        self.first_cycle = True
        self.total = 0

    def visited_plane(self):
        if self.first_cycle:
            return set(self.visited)
        obstacles = {(r, c) for r in range(self.H) for c in range(self.W)} - self.free
        return self.visited | obstacles

    def cycle(self, actions):
        snap = self.visited_plane()
        unvisited = self.H * self.W - len(snap)
        snap_pos, snap_plane = list(self.pos), set(self.pos_plane)
        out, done, own_planes = [0.0] * self.n, False, []
        for i, a in enumerate(actions):
            if done:
                break
            r, c = snap_pos[i]
            dr, dc = [(-1, 0), (0, 1), (1, 0), (0, -1)][a]
            cell = (r + dr, c + dc)
            self.total += 1
            if cell not in self.free:
                out[i] = INV
                own_planes.append(set(snap_plane))
                continue
            if cell in snap:
                self.revisits[i] += 1
                out[i] = REV - self.revisits[i] / (self.H * self.W)
            else:
                out[i] = NEW * (1 + max(self.H, self.W) / unvisited)
            self.pos[i] = cell
            self.visited.add(cell)
            own_planes.append((snap_plane - {snap_pos[i]}) | {cell})
            done = self.free <= self.visited
        self.first_cycle = False
        self.pos_plane = set().union(*own_planes) if self.trail else set(self.pos)
        return out, done

    def observation(self):
        """The map, visited and positions planes as nested lists of 0.0 / 1.0."""
        cells = [[(r, c) for c in range(self.W)] for r in range(self.H)]
        planes = (self.free, self.visited_plane(), self.pos_plane)
        return [[[float(cell in plane) for cell in row] for row in cells] for plane in planes]


@pytest.mark.parametrize("name", PAPER_MAPS)
@pytest.mark.parametrize(("n", "trail"), [(1, False), (2, False), (3, False), (2, True), (3, True)])
def test_random_trajectories_equal_the_reference_implementation(name, n, trail):
    grid = load_map(name).grid
    S, steps = 6, 200  # 1200 checked transitions per case; every 5x5 case completes episodes
    env = CoverageEnv(grid, n, (S,), position_trail=trail, max_cycles=10_000)
    refs = [ReferenceEnv(grid, n, trail) for _ in range(S)]
    g = torch.Generator().manual_seed(zlib.crc32(f"{name}-{n}-{trail}".encode()))
    td = env.reset()
    episodes = 0
    for _ in range(steps):
        actions = torch.randint(0, 4, (S, n), generator=g)
        td.set(("agents", "action"), actions)
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        got = rewards(nxt).tolist()
        terminated = nxt["terminated"].reshape(S).tolist()
        totals = nxt["total_actions"].reshape(S).tolist()
        observations = nxt["agents", "observation"][:, 0].tolist()  # UAV 0's, as the reference models it
        positions = nxt["agents", "position"].tolist()
        for s, ref in enumerate(refs):
            want, done = ref.cycle(actions[s].tolist())
            assert got[s] == pytest.approx(want)
            assert terminated[s] == done
            assert totals[s] == ref.total
            if not done:
                assert observations[s] == ref.observation()
                assert positions[s] == [list(p) for p in ref.pos]
            else:
                episodes += 1
                ref.reset()
    assert episodes > 0 or name != "5x5"


# ---------------------------------------------------------------- a scripted policy covers every map


def nearest_unvisited_action(grid, start, visited):
    """First move of a shortest path (BFS) from ``start`` to the nearest unvisited free cell."""
    H, W = len(grid), len(grid[0])
    queue, first = deque([start]), {start: None}
    while queue:
        cell = queue.popleft()
        if not visited[cell[0]][cell[1]]:
            while first[cell] is not None and first[cell][0] != start:
                cell = first[cell][0]
            return first[cell][1]
        for a, (dr, dc) in enumerate([(-1, 0), (0, 1), (1, 0), (0, -1)]):
            nxt = (cell[0] + dr, cell[1] + dc)
            if 0 <= nxt[0] < H and 0 <= nxt[1] < W and grid[nxt[0]][nxt[1]] == "." and nxt not in first:
                first[nxt] = (cell, a)
                queue.append(nxt)
    raise AssertionError("nothing left to visit")


@pytest.mark.parametrize("name", PAPER_MAPS)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_bfs_policy_covers_every_paper_map(name, n):
    grid = load_map(name).grid
    env = CoverageEnv(grid, n, (1,), sequential=True)
    td = env.reset()
    for _ in range(500):
        if td["done"].item():
            break
        visited = td["visited"][0].tolist()
        positions = [tuple(p) for p in td["agents", "position"][0].tolist()]
        # sequential semantics: later UAVs in the cycle aim past the cells earlier ones take
        actions, claimed = [], [row[:] for row in visited]
        for p in positions:
            a = nearest_unvisited_action(grid, p, claimed)
            actions.append(a)
            dr, dc = [(-1, 0), (0, 1), (1, 0), (0, -1)][a]
            claimed[p[0] + dr][p[1] + dc] = True
            if all(claimed[r][c] or grid[r][c] == "#" for r in range(len(grid)) for c in range(len(grid))):
                break
        actions += [0] * (n - len(actions))
        td = step(env, td, [actions])
    assert td["terminated"].item()
    assert td["coverage"].item() == 1.0
    assert td["visited"][0].sum().item() == load_map(name).free_cells
    assert td["invalid_actions"].item() == 0


def test_frontier_mask_marks_the_valid_moves_into_unvisited_cells():
    layout = load_map("5x5", n_uavs=2)
    env = CoverageEnv(layout.grid, 2, (1,), frontier_mask=True)
    check_env_specs(env, seed=0)
    td = env.reset()
    assert td["agents", "frontier_mask"][0].tolist() == [[False, True, True, False]] * 2  # right, down from (0,0)
    td["agents", "action"] = torch.tensor([[1, 2]])  # UAV 0 right to (0,1), UAV 1 down to (1,0)
    td = env.step(td)["next"]
    mask = td["agents", "frontier_mask"][0]
    # (0,1): up invalid, right (0,2) new, down (1,1) an obstacle, left (0,0) visited
    assert mask[0].tolist() == [False, True, False, False]
    # (1,0): up (0,0) visited, right (1,1) an obstacle, down (2,0) new, left off the map
    assert mask[1].tolist() == [False, False, True, False]
    assert (mask <= td["agents", "action_mask"][0]).all()
