"""The generalist: distance fields, the turn-by-turn environment, training maps, the network,
training and its resume, and ``planner=policy`` (fallback, search, plan.json, bad input)."""

from __future__ import annotations

import dataclasses
import json
import random
import subprocess
import sys
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from uavswarm.algorithms.generalist.config import config_from_dict
from uavswarm.algorithms.generalist.maps import TrainingMaps
from uavswarm.algorithms.generalist.net import LocalQNets, WindowQNet
from uavswarm.algorithms.generalist.policy import (
    SEARCH_TEMPERATURES,
    Rollout,
    fly_policy,
    load_weights,
    save_weights,
    search_alone,
)
from uavswarm.algorithms.generalist.trainer import margin_loss
from uavswarm.errors import UavswarmError
from uavswarm.planners import make_plan
from uavswarm.planners.plan_file import plan_from_dict, plan_to_dict
from uavswarm.task.fields import UNREACHABLE, DistanceGraph
from uavswarm.task.generator import MapSpec, generate_map
from uavswarm.task.maps import MOVES, load_map
from uavswarm.task.replay import replay
from uavswarm.task.suite import TRAINING_SEED_LIMIT, case, held_out
from uavswarm.task.turns import N_PLANES, SPREAD, TurnCoverageEnv

ROOT = Path(__file__).resolve().parent.parent


def bfs(grid: list[str], sources: list[tuple[int, int]]) -> dict[tuple[int, int], int]:
    """Independent multi-source BFS over the free cells."""
    dist = {s: 0 for s in sources if grid[s[0]][s[1]] == "."}
    queue = deque(dist)
    while queue:
        r, c = queue.popleft()
        for dr, dc in MOVES[:4]:
            n = (r + dr, c + dc)
            if 0 <= n[0] < len(grid) and 0 <= n[1] < len(grid[0]) and grid[n[0]][n[1]] == "." and n not in dist:
                dist[n] = dist[(r, c)] + 1
                queue.append(n)
    return dist


def assert_same_weights(a: torch.nn.Module, b: torch.nn.Module) -> None:
    """The two networks hold the same tensors under the same names."""
    sa, sb = a.state_dict(), b.state_dict()
    assert list(sa) == list(sb)
    for k in sa:
        assert torch.equal(sa[k], sb[k]), k


def test_distance_field_equals_bfs_on_a_batch_of_different_maps():
    maps = [
        generate_map(MapSpec(9, 11, 0.3, shape, "anywhere", 1, seed)) for seed, shape in ((1, "walls"), (2, "blocks"))
    ]
    free = np.zeros((2, 10, 12), dtype=bool)  # padded past both maps
    for b, m in enumerate(maps):
        free[b, :9, :11] = [[ch == "." for ch in row] for row in m.grid]
    rng = random.Random(0)
    sources = np.zeros_like(free)
    chosen = []
    for b, m in enumerate(maps):
        cells = [(r, c) for r in range(9) for c in range(11) if m.grid[r][c] == "."]
        chosen.append(rng.sample(cells, 3))
        for r, c in chosen[-1]:
            sources[b, r, c] = True
    field = DistanceGraph(free).field(sources)
    for b, m in enumerate(maps):
        expected = bfs(m.grid, chosen[b])
        for r in range(10):
            for c in range(12):
                want = expected.get((r, c), UNREACHABLE) if r < 9 and c < 11 else UNREACHABLE
                assert field[b, r, c] == want
    assert (DistanceGraph(free).field(np.zeros_like(free)) == UNREACHABLE).all()
    # with a start value per source (multiples of 1/8, as the target field's): min of |cell, s| + offset[s]
    offset = np.zeros(free.shape)
    for b in range(2):
        for k, (r, c) in enumerate(chosen[b]):
            offset[b, r, c] = [0.0, 2.625, 40.125][k]
    field = DistanceGraph(free).offset_field(sources, offset)
    for b, m in enumerate(maps):
        reach = [(bfs(m.grid, [cell]), offset[b][cell]) for cell in chosen[b]]
        for r in range(10):
            for c in range(12):
                want = min((d[(r, c)] + o for d, o in reach if (r, c) in d), default=UNREACHABLE)
                assert field[b, r, c] == want
    assert (DistanceGraph(free).offset_field(np.zeros_like(free), offset) == UNREACHABLE).all()


def paper_maps(k: int):
    cases = [load_map(m, n) for m in ("5x5", "7x7", "9x9") for n in (1, 3)]
    return cases[k % len(cases)]


def test_turn_env_specs_and_map_order():
    env = TurnCoverageEnv(paper_maps, 3, 9, 9, 3)
    check_env_specs(env)
    env = TurnCoverageEnv(paper_maps, 3, 9, 9, 3)
    env.reset()
    assert [m.name for m in env.layouts] == ["5x5", "5x5", "7x7"]  # maps 0, 1, 2 in replica order
    assert env.n_uavs.tolist() == [1, 3, 1]
    assert env.free[0, 5:].sum() == 0 and env.free[0, :, 5:].sum() == 0  # padding is obstacle


def test_an_episode_is_the_paper_metric_and_replays_in_coverage_env():
    """Fly the fallback rule on a paper map: the turn env's count, reward and coverage equal the
    lock-step CoverageEnv replay of the same actions."""
    layout = load_map("9x9", 3)
    env = TurnCoverageEnv(lambda k: layout, 1, 9, 9, 3)
    td = env.reset()
    actions, rewards = [], 0.0
    while True:
        a = env.shortest_moves()
        assert td["action_mask"][0, a[0]]
        actions.append(int(a[0]))
        td = env.step(td.set("action", a))["next"]
        rewards += float(td["reward"])
        if td["done"].any():
            break
    assert td["terminated"].all() and float(td["coverage"]) == 1.0
    total = len(actions)
    assert int(td["total_actions"]) == total
    assert rewards == layout.free_cells - 1 - total  # one cell covered at the start
    per_uav = [actions[i::3] for i in range(3)]
    flown = replay(layout, per_uav)
    assert flown.total_actions == total and flown.covered


def test_observation_planes():
    layout = load_map("7x7", 3)
    env = TurnCoverageEnv(lambda k: layout, 1, 9, 9, 3, radius=4)
    td = env.reset()
    obs = td["observation"][0]
    assert obs.shape == (N_PLANES, 9, 9)
    centre = obs[:, 4, 4]
    assert centre[0] == 1.0  # the acting UAV stands on a free cell
    assert obs[2].sum() == 2  # the two other UAVs share the launch cell
    assert centre[4] == 0.0 and centre[5] == 0.0  # relative distances are 0 where the UAV is
    assert obs[0, :4, :4].sum() == 0  # above and left of (0, 0): off the map, read as obstacle
    assert td["scalars"][0, 4] == pytest.approx(3 / 8)


def test_training_maps_are_seeded_and_never_held_out(monkeypatch):
    maps = TrainingMaps(0, 5, 12, 4, 0.3)
    first = [maps(k) for k in range(6)]
    assert [m.grid for m in first] == [maps(k).grid for k in range(6)]
    assert [m.grid for m in first] != [TrainingMaps(1, 5, 12, 4, 0.3)(k).grid for k in range(6)]
    assert not any(held_out(m) for m in first)
    assert all(5 <= m.height <= 12 and 1 <= len(m.starts) <= 4 for m in first)
    # a map that were held out is replaced by the stream's next draw
    banned = first[2].grid
    monkeypatch.setattr("uavswarm.algorithms.generalist.maps.held_out", lambda m: m.grid == banned)
    assert maps(2).grid != banned and maps(3).grid == first[3].grid
    assert TRAINING_SEED_LIMIT <= 10_000_000


def base_values(**changes) -> dict:
    values = yaml.safe_load((ROOT / "conf" / "generalist.yaml").read_text())
    values.pop("hydra")
    values.pop("out")
    values.update(
        min_size=5, max_size=7, max_uavs=2, envs=4, steps=24, batch_size=16, buffer_size=200,
        learning_starts=32, eval_every=12, eval_maps=1, checkpoint_every=0, progress=False, channels=4, hidden=16,
    )  # fmt: skip
    values.update(changes)
    return values


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [("max_size", 3, "at least"), ("gamma", 1.5, "gamma"), ("tune_map", "nope", "unknown suite case"),
     ("init", "/no/such.pt", "no such file"), ("envs", 0, "envs"), ("tune_method", "anneal", "tune_method"),
     ("tune_flights", 0, "tune_flights"), ("tune_mode", "shared", "tune_mode"),
     ("tune_mode", "local", "tune_map=CASE"), ("method", "expert", "set init=FILE"), ("method", "ppo", "method"),
     ("expert_search", "beam", "expert_search"), ("expert_eval_every", 0, "expert_eval_every"),
     ("tune_polish", -1, "tune_polish"), ("eval_maps", 13, "eval_maps must be at most 12"),
     ("device", "tpu", "device must be cpu, cuda or cuda:N"), ("device", "cuda:x", "device must be")],
)  # fmt: skip
def test_bad_config_is_one_error(key, value, words):
    with pytest.raises(UavswarmError, match=words):
        config_from_dict(base_values(**{key: value}))


def test_network_reads_any_window_batch():
    net = WindowQNet(5, 4, 16)
    q = net(torch.zeros(3, 2, N_PLANES, 11, 11), torch.zeros(3, 2, 5))
    assert q.shape == (3, 2, 4)


def test_the_forward_pass_is_the_modules_and_frozen_is_the_forward_pass():
    """The functional forward pass (in-place ReLUs) gives the values and gradients of the
    modules called in turn, bit for bit; the frozen scorer of a flight gives the forward pass's
    values, for the shared network and for a network per UAV (rows of several UAVs mixed)."""
    torch.manual_seed(0)
    net = WindowQNet(5, 8, 32)
    twin = WindowQNet(5, 8, 32)
    twin.load_state_dict(net.state_dict())
    observation, scalars = (torch.rand(6, N_PLANES, 11, 11) > 0.5).float(), torch.rand(6, 5)
    q = net(observation, scalars)
    expected = twin.head(torch.cat([twin.conv(observation), scalars], dim=-1))
    assert torch.equal(q, expected)
    q.square().sum().backward()
    expected.square().sum().backward()
    assert all(torch.equal(a.grad, b.grad) for a, b in zip(net.parameters(), twin.parameters(), strict=True))
    with torch.no_grad():
        assert torch.equal(net.frozen()(observation[:1], scalars[:1]), net(observation[:1], scalars[:1]))
        local = LocalQNets.from_shared(net, 3)
        for u, one in enumerate(local.nets):
            one.head[2].bias.add_(u)
        uav = torch.tensor([0, 2, 1, 2, 0, 1])
        assert torch.equal(local.frozen()(observation, scalars, uav), local(observation, scalars, uav))
        assert torch.equal(local(observation, scalars, uav)[1], local.nets[2](observation[1:2], scalars[1:2])[0])


def trained(tmp_path: Path, **changes):
    from uavswarm.algorithms.generalist.trainer import GeneralistRun

    run = GeneralistRun(config_from_dict(base_values(**changes)), tmp_path)
    return run, run.run()


def test_training_is_deterministic_and_resumes_exactly(tmp_path, monkeypatch):
    from uavswarm.algorithms.generalist import trainer
    from uavswarm.algorithms.generalist.trainer import GeneralistRun
    from uavswarm.rl.stopping import RunInterruptedError

    monkeypatch.setattr(trainer, "LOG_EVERY", 4)  # the stop at step 10 falls inside a logged interval
    run, summary = trained(tmp_path / "a")
    assert summary["steps"] == 24 and (tmp_path / "a" / "generalist.pt").exists()
    assert [e["step"] for e in summary["history"] if "loss" in e] == [8, 12, 16, 20, 24]
    assert not (tmp_path / "a" / "checkpoint.pt").exists()
    _, again = trained(tmp_path / "b")
    assert again["history"] == summary["history"]
    # stopped by a signal at step 10, then resumed by a new run into the same folder
    cfg = config_from_dict(base_values())
    stopped = GeneralistRun(cfg, tmp_path / "c")
    anneal = stopped.explore.step

    def interrupt(frames):  # called once per step: at step 10, as if SIGTERM had come
        anneal(frames)
        if stopped.step == 10:
            stopped.stop_signal = 15

    stopped.explore.step = interrupt
    with pytest.raises(RunInterruptedError, match="step 10"):
        stopped.run()
    resumed = GeneralistRun(cfg, tmp_path / "c")
    assert resumed.step == 10
    final = resumed.run()
    assert final["history"] == summary["history"]
    assert_same_weights(run.net, resumed.net)


def test_fine_tuning_starts_from_the_given_weights(tmp_path):
    trained(tmp_path / "a")
    start = tmp_path / "a" / "generalist.pt"
    run, _ = trained(tmp_path / "b", init=str(start), tune_map="paper-5x5-2uav", tune_method="dqn", steps=12)
    assert (run.env.height, run.env.width, run.env.max_uavs) == (5, 5, 2)
    assert {layout.name for layout in run.env.layouts} == {"5x5"}
    _, info = load_weights(tmp_path / "b" / "generalist.pt")
    assert [row["case"] for row in info["validation"]] == ["paper-5x5-2uav"]
    with pytest.raises(UavswarmError, match="radius"):
        trained(tmp_path / "c", init=str(start), radius=3)


@pytest.fixture
def checkpoint(tmp_path) -> Path:
    torch.manual_seed(0)
    path = tmp_path / "generalist.pt"
    save_weights(path, WindowQNet(5, 4, 16), {"step": 0})
    return path


def test_fallback_finishes_what_a_looping_policy_cannot(checkpoint):
    net, info = load_weights(checkpoint)
    assert info == {"step": 0}
    for p in net.parameters():
        torch.nn.init.zeros_(p)  # every move scores the same: the first valid one, for ever
    layout = load_map("6x6", 2)
    flight = fly_policy(net, layout)[0]
    assert isinstance(flight, Rollout) and flight.fallback_moves > 0
    flown = replay(layout, [flight.actions[i::2] for i in range(2)])
    assert flown.covered and flown.total_actions == flight.total_actions


def test_policy_planner_plan_replays_and_search_is_seeded(checkpoint):
    layout = load_map("7x7", 2)
    plan = make_plan(layout, "policy", checkpoint=str(checkpoint))
    assert plan.covered and plan.details["flights"] == 1
    assert 0 <= plan.details["load_seconds"] <= plan.seconds
    assert plan_from_dict(plan_to_dict(plan)).details == plan.details  # the file's figures replay
    searched = make_plan(layout, "policy", checkpoint=str(checkpoint), rollouts=10, seed=3)
    again = make_plan(layout, "policy", checkpoint=str(checkpoint), rollouts=10, seed=3)
    assert searched.actions == again.actions and searched.details["flights"] == 11
    assert searched.total_actions <= plan.total_actions == plan.details["greedy_total_actions"]
    # planner.endgame and planner.opening reach the search: each plan is search_alone's best flight
    net = load_weights(checkpoint)[0]
    for endgame, opening in ((True, 256), (False, 256), (True, 0), (True, 4)):
        planned = make_plan(
            layout, "policy", checkpoint=str(checkpoint), rollouts=10, seed=3, endgame=endgame, opening=opening
        )
        best = search_alone(
            net,
            layout,
            10,
            SEARCH_TEMPERATURES,
            torch.Generator().manual_seed(3),
            lambda: False,
            endgame=endgame,
            opening=opening,
        )[1]
        assert planned.total_actions == best.total_actions
        assert planned.actions == [best.actions[i::2] for i in range(2)]


def test_the_policy_planner_flies_on_one_thread_and_restores_torchs(checkpoint, monkeypatch):
    """Beside another busy process, torch's threads waiting on each other made a greedy plan fifty
    times slower: the planner scores every window on one thread, and leaves torch as it found it."""
    from uavswarm.planners import policy as planner

    net = load_weights(checkpoint)[0]
    seen = []

    class Counting(torch.nn.Module):  # the network as it is, noting torch's threads at each call
        per_uav, radius = False, net.radius

        def forward(self, observation, scalars, uav=None):
            seen.append(torch.get_num_threads())
            return net(observation, scalars)

    monkeypatch.setattr(planner, "network", lambda path: Counting())
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        plan = make_plan(load_map("7x7", 2), "policy", checkpoint=str(checkpoint), rollouts=4, seed=1)
        assert plan.covered and seen and set(seen) == {1}
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_polish_is_the_route_local_search_from_the_searchs_best_flight(checkpoint):
    from uavswarm.planners.flight import fly
    from uavswarm.planners.grid import Deadline, Grid
    from uavswarm.planners.improve import polish
    from uavswarm.planners.policy import walks_of

    layout = load_map("8x8", 2)
    searched = make_plan(layout, "policy", checkpoint=str(checkpoint), rollouts=10, seed=3)
    plan = make_plan(layout, "policy", checkpoint=str(checkpoint), rollouts=10, seed=3, polish=30)
    again = make_plan(layout, "policy", checkpoint=str(checkpoint), rollouts=10, seed=3, polish=30)
    assert plan.actions == again.actions and plan.covered
    assert plan.details["search_total_actions"] == searched.total_actions  # the same search came first
    assert plan.details["polish"]["kicks"] == 30
    # the plan is improve.polish of the search's best flight, computed here on its own
    grid = Grid(layout)
    best = search_alone(
        load_weights(checkpoint)[0], layout, 10, SEARCH_TEMPERATURES, torch.Generator().manual_seed(3), lambda: False
    )[1]
    walks, details = polish(grid, walks_of(grid, best.actions), Deadline(60), "total_actions", 30, 3)
    assert details == plan.details["polish"] and plan.actions == fly(grid, walks).actions
    assert plan.details["polish"]["improved"] and plan.total_actions < searched.total_actions
    flown = replay(layout, plan.actions)
    assert flown.covered and flown.total_actions == plan.total_actions


def test_bad_checkpoints_are_one_error(tmp_path, checkpoint):
    layout = load_map("5x5", 1)
    with pytest.raises(UavswarmError, match="not found"):
        make_plan(layout, "policy", checkpoint=str(tmp_path / "missing.pt"))
    with pytest.raises(UavswarmError, match="policy checkpoint is not a file"):
        make_plan(layout, "policy", checkpoint=str(tmp_path))
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(UavswarmError, match="not a readable policy checkpoint"):
        make_plan(layout, "policy", checkpoint=str(junk))
    other = tmp_path / "other.pt"
    torch.save({"format": 1, "kind": "dqn"}, other)
    with pytest.raises(UavswarmError, match="not a generalist policy checkpoint"):
        make_plan(layout, "policy", checkpoint=str(other))
    older = tmp_path / "older.pt"  # weights trained on the share field, before the target field
    saved = torch.load(checkpoint, weights_only=True)
    torch.save({**saved, "format": 1}, older)
    with pytest.raises(UavswarmError, match=r"of this version of uavswarm \(weights format 1, this version reads 2"):
        make_plan(layout, "policy", checkpoint=str(older))
    text = tmp_path / "text.pt"
    text.write_text("epochs: 10\n")  # torch's unpickler raises a KeyError on it
    with pytest.raises(UavswarmError, match="not a readable policy checkpoint"):
        make_plan(layout, "policy", checkpoint=str(text))
    broken = tmp_path / "nan.pt"
    torch.save({**saved, "state": {k: v * float("nan") for k, v in saved["state"].items()}}, broken)
    with pytest.raises(UavswarmError, match=r"incompatible policy checkpoint \(its weights hold NaN or infinity"):
        make_plan(layout, "policy", checkpoint=str(broken))
    torch.save({**saved, "settings": {**saved["settings"], "radius": -5}}, broken)
    with pytest.raises(UavswarmError, match="radius must be a positive integer, got -5"):
        make_plan(layout, "policy", checkpoint=str(broken))
    torch.save({**saved, "settings": {**saved["settings"], "hidden": 10**9}}, broken)  # nothing that size is built
    with pytest.raises(UavswarmError, match="its tensors do not match the network its settings declare"):
        make_plan(layout, "policy", checkpoint=str(broken))
    with pytest.raises(UavswarmError, match="non-negative integer"):
        make_plan(layout, "policy", checkpoint=str(checkpoint), rollouts=-1)


def test_fields_of_dataclass_are_all_in_the_yaml():
    from uavswarm.algorithms.generalist.config import GeneralistConfig

    documented = yaml.safe_load((ROOT / "conf" / "generalist.yaml").read_text())
    assert {f.name for f in dataclasses.fields(GeneralistConfig)} == set(documented) - {"hydra", "out"}


def test_the_margin_loss_pulls_towards_the_teacher():
    layout = load_map("8x8", 3)
    env = TurnCoverageEnv(lambda k: layout, 1, 8, 8, 3)
    td = env.reset()

    class Fixed(torch.nn.Module):
        def __init__(self, q):
            super().__init__()
            self.q = q

        def forward(self, observation, scalars, uav=None):
            return self.q.expand(observation.shape[0], 4)

    batch = TensorDict(
        {"observation": td["observation"], "scalars": td["scalars"], "action_mask": torch.ones(1, 4, dtype=torch.bool),
         "teacher": torch.tensor([2])}, batch_size=[1],
    )  # fmt: skip
    assert float(margin_loss(Fixed(torch.tensor([0.0, 0.0, 1.0, 0.0])), batch, 0.8)) == 0.0  # teacher ahead by 1
    assert float(margin_loss(Fixed(torch.tensor([0.0, 0.0, 0.5, 0.0])), batch, 0.8)) == pytest.approx(0.3)
    assert float(margin_loss(Fixed(torch.tensor([2.0, 0.0, 0.0, 0.0])), batch, 0.8)) == pytest.approx(2.8)


def generalist(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.generalist", *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )


def test_the_command_trains_resumes_nothing_twice_and_refuses_bad_input(tmp_path):
    tiny = ["min_size=5", "max_size=6", "max_uavs=2", "envs=2", "steps=16", "batch_size=8", "buffer_size=64",
            "learning_starts=16", "eval_every=8", "eval_maps=1", "channels=4", "hidden=8",
            "progress=false"]  # fmt: skip
    out = tmp_path / "run"
    done = generalist(*tiny, f"out={out}")
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "training.json").read_text())
    assert summary["steps"] == 16 and summary["transitions"] == 32
    assert [e["step"] for e in summary["history"] if "validation_actions_per_cell" in e] == [8, 16]
    net, info = load_weights(out / "generalist.pt")
    assert net.settings() == {"radius": 5, "channels": 4, "hidden": 8} and info["step"] in (8, 16)
    again = generalist(*tiny, f"out={out}")
    assert again.returncode == 0 and "skipping" in again.stdout
    # a finished folder of another configuration is refused, not taken for this run's
    kept = (out / "training.json").read_bytes(), (out / "generalist.pt").read_bytes()
    other = generalist(*tiny, "hidden=16", f"out={out}")
    assert other.returncode == 2 and other.stderr.count("\n") == 1
    assert "written by another configuration (differs in hidden)" in other.stderr
    assert ((out / "training.json").read_bytes(), (out / "generalist.pt").read_bytes()) == kept
    (out / "training.json").write_text('{"config":')
    cut = generalist(*tiny, f"out={out}")
    assert cut.returncode == 2
    assert cut.stderr.strip().endswith("not a readable run summary (JSONDecodeError); delete it to train again")
    # a run that fails to build (here: a checkpoint torch did not write) leaves no TensorBoard log
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "checkpoint.pt").write_text("epochs: 10\n")
    failed = generalist(*tiny, f"out={broken}")
    assert failed.returncode == 2 and "not a readable checkpoint" in failed.stderr
    assert not (broken / "tensorboard").exists() and not list(broken.rglob("events.out.tfevents*"))
    bad = generalist("gamma=2", f"out={tmp_path / 'bad'}")
    assert bad.returncode == 2 and bad.stderr.strip() == "error: gamma must be in [0.0, 1.0], got 2.0"


def test_a_deadline_drops_the_flights_still_in_the_air(checkpoint):
    net, _ = load_weights(checkpoint)
    layout = load_map("6x6", 2)
    assert fly_policy(net, layout, 4, 1.0, torch.Generator().manual_seed(0), deadline=lambda: True) == []
    plan = make_plan(layout, "policy", checkpoint=str(checkpoint), rollouts=1000, time_limit=0.5)
    assert plan.covered and 1 <= plan.details["flights"] < 1001  # the greedy flight is always flown


def independent_target(env: TurnCoverageEnv, layout) -> dict[tuple[int, int], float]:
    """The target field by plain BFS over the grid: ``min over uncovered c of |x, c| - SPREAD
    d_others(c)``, ``d_others`` the environment's unreachable where no other UAV gets."""
    H, W, n, u = layout.height, layout.width, int(env.n_uavs[0]), int(env.turn[0])
    cells = [divmod(int(p), W) for p in env.pos[0, :n]]
    d_others = bfs(layout.grid, [cell for k, cell in enumerate(cells) if k != u])
    target: dict[tuple[int, int], float] = {}
    for r, c in ((r, c) for r in range(H) for c in range(W) if env.free[0, r, c] and not env.visited[0, r, c]):
        pull = SPREAD * d_others.get((r, c), UNREACHABLE)
        for cell, d in bfs(layout.grid, [(r, c)]).items():
            target[cell] = min(target.get(cell, float("inf")), d - pull)
    return target


@pytest.mark.parametrize("uavs", [1, 3, 6])
def test_the_target_field_pulls_each_uav_away_from_the_others(uavs):
    """The teacher's field equals a plain BFS computation at every step of the teacher's flight,
    one UAV (the nearest uncovered cell), three and six; its observation planes and scalar follow it."""
    layout = generate_map(MapSpec(9, 10, 0.2, "blocks", "corner", uavs, seed=3))
    env = TurnCoverageEnv(lambda k: layout, 1, 9, 10, uavs)
    td = env.reset()
    W, r = 10, env.radius
    steps = 0
    while not bool(td["terminated"][0, 0]):
        f = env.fields()
        expected = independent_target(env, layout)
        got = {(k // W, k % W): float(v) for k, v in enumerate(f["target"].view(-1)) if env.free.view(-1)[k]}
        assert got == {cell: expected.get(cell, UNREACHABLE) for cell in got}
        here = divmod(int(env.pos[0, env.turn[0]]), W)
        rel = td["observation"][0, 5]
        for (dr, dc), cell in ((d, (here[0] + d[0], here[1] + d[1])) for d in [(0, 1), (1, 0), (-2, 1)]):
            if cell in got:
                value = min(max(got[cell] - got[here], -r), r) / r
                assert float(rel[r + dr, r + dc]) == pytest.approx(value, abs=1e-6)
        d_unc = float(f["uncovered"].view(-1)[int(env.pos[0, env.turn[0]])])
        assert float(td["scalars"][0, 1]) == pytest.approx(max(got[here] - d_unc, -64.0) / 16.0)
        td = env.step(td.set("action", td["teacher"]))["next"]
        steps += 1
    assert steps > 60


def test_the_teacher_keeps_to_the_edge_of_what_is_left():
    """Of the moves that lower the target field most, the teacher takes the one onto the cell
    with the fewest uncovered neighbours, the first in action order on ties (checked against a
    count over the grid at every step of a flight)."""
    layout = generate_map(MapSpec(9, 10, 0.2, "mixed", "corner", 2, seed=4))
    env = TurnCoverageEnv(lambda k: layout, 1, 9, 10, 2)
    td = env.reset()
    H, W = 9, 10
    ties_seen = 0
    while not bool(td["terminated"][0, 0]):
        target = env.fields()["target"].view(-1)
        uncovered = (env.free & ~env.visited)[0]
        here = int(env.pos[0, env.turn[0]])
        scores = {}
        for a, (dr, dc) in enumerate(MOVES[:4]):
            r, c = here // W + dr, here % W + dc
            if 0 <= r < H and 0 <= c < W and env.free[0, r, c]:
                around = sum(bool(uncovered[r + u, c + v]) for u, v in MOVES[:4] if 0 <= r + u < H and 0 <= c + v < W)
                scores[a] = (float(target[r * W + c]), around, a)
        lowest = min(s[0] for s in scores.values())
        ties_seen += sum(s[0] == lowest for s in scores.values()) > 1
        assert int(td["teacher"][0]) == min(scores.values())[2]
        td = env.step(td.set("action", td["teacher"]))["next"]
    assert ties_seen > 10  # the rule was put to the test


@pytest.mark.parametrize("mode", ["global", "local"])
def test_search_fine_tuning_imitates_its_best_flight_and_resumes_exactly(tmp_path, checkpoint, mode):
    """Rounds of search then imitation: the best flight only gets shorter, replays to its length,
    and the imitation pulls the network towards it; the same run twice, and a run stopped after
    its first round and resumed, give the same rounds and weights (the shared network, and a
    network per UAV)."""
    from uavswarm.algorithms.generalist.tuning import SearchTuning, flight_states
    from uavswarm.planners.policy import polish_flight
    from uavswarm.rl.stopping import RunInterruptedError

    values = base_values(init=str(checkpoint), tune_map="paper-6x6-2uav", tune_mode=mode, tune_rounds=3,
                         tune_patience=0, tune_flights=6, tune_updates=40, tune_polish=20)  # fmt: skip
    cfg = config_from_dict(values)
    run = SearchTuning(cfg, tmp_path / "a", polish=polish_flight)
    assert isinstance(run.net, LocalQNets) == (mode == "local")
    summary = run.run()
    assert summary["steps"] == 3 and len(summary["history"]) == 3
    bests = [e["best_total_actions"] for e in summary["history"]]
    assert bests == sorted(bests, reverse=True) and bests[-1] == summary["best_total_actions"]
    assert bests[-1] == min(e["polished_total_actions"] for e in summary["history"])
    # the first round's flight is polished (the random network's search leaves much to shorten)
    first = summary["history"][0]
    assert first["polished_total_actions"] < first["search_best_total_actions"]
    assert all(e["polished_total_actions"] <= e["search_best_total_actions"] for e in summary["history"])
    layout = case("paper-6x6-2uav").layout()
    flown = replay(layout, [summary["best_actions"][i::2] for i in range(2)])
    assert flown.covered and flown.total_actions == summary["best_total_actions"]
    start, _ = load_weights(checkpoint)
    kept, info = load_weights(tmp_path / "a" / "generalist.pt")
    assert (
        fly_policy(kept, layout)[0].total_actions
        == summary["tuned_greedy_total_actions"]
        == info["validation"][0]["total_actions"]
    )
    batch = flight_states(layout, 5, summary["best_actions"])
    assert batch["teacher"].tolist() == summary["best_actions"]
    with torch.no_grad():
        assert float(margin_loss(run.net, batch, 0.8)) < float(margin_loss(start, batch, 0.8))
    assert not (tmp_path / "a" / "checkpoint.pt").exists()

    def rounds(history):  # the history without the wall time
        return [{k: v for k, v in entry.items() if k != "seconds"} for entry in history]

    again = SearchTuning(cfg, tmp_path / "b", polish=polish_flight).run()
    assert rounds(again["history"]) == rounds(summary["history"])
    stopped = SearchTuning(cfg, tmp_path / "c", polish=polish_flight)
    first_round = stopped.round

    def interrupted():  # a SIGTERM during the first round
        stopped.stop_signal = 15
        return first_round()

    stopped.round = interrupted
    with pytest.raises(RunInterruptedError, match="after round 1"):
        stopped.run()
    resumed = SearchTuning(cfg, tmp_path / "c", polish=polish_flight)
    assert resumed.step == 1 and type(resumed.net) is type(run.net)
    assert rounds(resumed.run()["history"]) == rounds(summary["history"])
    assert_same_weights(run.net, resumed.net)
    with pytest.raises(UavswarmError, match="init="):
        SearchTuning(config_from_dict({**values, "init": ""}), tmp_path / "d", polish=polish_flight)
    with pytest.raises(UavswarmError, match="tune_polish: no route local search"):
        SearchTuning(cfg, tmp_path / "e")


def test_the_fine_tuning_command(tmp_path, checkpoint):
    out = tmp_path / "tuned"
    args = [f"init={checkpoint}", "tune_map=paper-5x5-1uav", "tune_rounds=2", "tune_flights=4", "tune_updates=5"]
    done = generalist(*args, f"out={out}")
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "training.json").read_text())
    assert summary["steps"] == 2 and f"best flight {summary['best_total_actions']} actions" in done.stdout
    assert load_weights(out / "generalist.pt")[0].settings() == {"radius": 5, "channels": 4, "hidden": 16}
    bad = generalist(*args[1:], f"out={tmp_path / 'bad'}")
    assert bad.returncode == 2 and "set init=FILE" in bad.stderr and bad.stderr.count("\n") == 1


def test_local_networks_score_each_row_by_its_own_uav():
    torch.manual_seed(0)
    shared = WindowQNet(5, 4, 16)
    local = LocalQNets.from_shared(shared, 3)
    observation, scalars = torch.rand(7, N_PLANES, 11, 11), torch.rand(7, 5)
    uav = torch.tensor([0, 2, 1, 1, 0, 2, 2])
    with torch.no_grad():
        assert torch.allclose(local(observation, scalars, uav), shared(observation, scalars), atol=1e-6)
        for p in local.nets[1].parameters():
            p.add_(0.1)
        q = local(observation, scalars, uav)
        for row, u in enumerate(uav.tolist()):
            alone = local(observation[row : row + 1], scalars[row : row + 1], uav[row : row + 1])
            assert torch.allclose(q[row], alone[0], atol=1e-6)
            assert torch.allclose(q[row], shared(observation[row], scalars[row]), atol=1e-6) == (u != 1)
    with pytest.raises(ValueError, match="acting UAV"):
        local(observation, scalars)
    batch = TensorDict(
        {"observation": observation, "scalars": scalars, "action_mask": torch.ones(7, 4, dtype=torch.bool),
         "teacher": torch.zeros(7, dtype=torch.long), "uav": torch.zeros(7, dtype=torch.long)}, batch_size=[7],
    )  # fmt: skip
    margin_loss(local, batch, 0.8).backward()  # only UAV 0's states: only its network learns
    assert all(p.grad is not None for p in local.nets[0].parameters())
    assert all(p.grad is None for net in local.nets[1:] for p in net.parameters())
    local.zero_grad(set_to_none=True)
    batch["uav"] = uav
    margin_loss(local, batch, 0.8).backward()  # each network's gradient: from its own rows alone
    for u, net in enumerate(local.nets):
        rows = uav == u
        alone = margin_loss(net, batch[rows], 0.8) * int(rows.sum()) / len(uav)
        expected = torch.autograd.grad(alone, list(net.parameters()))
        for p, g in zip(net.parameters(), expected, strict=True):
            assert torch.allclose(p.grad, g, atol=1e-6)
    with pytest.raises(ValueError, match=r"must lie in 0\.\.2"):
        local(observation, scalars, torch.full((7,), 3))


def test_local_fine_tuning_starts_as_the_generalist_and_plans_only_its_swarm(tmp_path, checkpoint):
    """tune_mode=local: a network per UAV, each a copy of the generalist (so its first search flies
    the generalist's greedy flight), each then imitating its own UAV's moves; the kept weights
    load as the per-UAV networks and refuse a map with another number of UAVs."""
    from uavswarm.algorithms.generalist.tuning import SearchTuning

    values = base_values(init=str(checkpoint), tune_map="paper-6x6-3uav", tune_mode="local", tune_rounds=2,
                         tune_flights=6, tune_updates=40, tune_polish=0)  # fmt: skip
    layout = case("paper-6x6-3uav").layout()
    generalist, _ = load_weights(checkpoint)
    run = SearchTuning(config_from_dict(values), tmp_path / "local")
    assert isinstance(run.net, LocalQNets) and run.net.uavs == 3
    assert fly_policy(run.net, layout)[0] == fly_policy(generalist, layout)[0]
    summary = run.run()
    assert summary["history"][0]["search_greedy_total_actions"] == fly_policy(generalist, layout)[0].total_actions
    flown = replay(layout, [summary["best_actions"][i::3] for i in range(3)])
    assert flown.covered and flown.total_actions == summary["best_total_actions"]
    kept, _ = load_weights(tmp_path / "local" / "generalist.pt")
    assert isinstance(kept, LocalQNets) and kept.settings() == {"uavs": 3, "radius": 5, "channels": 4, "hidden": 16}
    assert fly_policy(kept, layout)[0].total_actions == summary["tuned_greedy_total_actions"]
    start = dict(generalist.named_parameters())
    for net in run.net.nets:  # every UAV's network learnt from its own moves
        assert any(not torch.equal(p, start[k]) for k, p in net.named_parameters())
    plan = make_plan(layout, "policy", checkpoint=str(tmp_path / "local" / "generalist.pt"), rollouts=4, seed=1)
    assert plan.covered and plan.total_actions <= summary["tuned_greedy_total_actions"]
    with pytest.raises(UavswarmError, match="each of 3 UAVs"):
        make_plan(load_map("6x6", 2), "policy", checkpoint=str(tmp_path / "local" / "generalist.pt"))
    with pytest.raises(UavswarmError, match="start from a shared one"):  # the copies are not a generalist
        SearchTuning(config_from_dict({**values, "init": str(tmp_path / "local" / "generalist.pt")}), tmp_path / "x")
    # a polish that finds nothing shorter leaves the run as it was: the search's stream is its own
    calls = []

    def nothing_shorter(layout, actions, kicks, seed):
        calls.append((kicks, seed))
        return actions

    polished = SearchTuning(config_from_dict({**values, "tune_polish": 7}), tmp_path / "p", polish=nothing_shorter)
    history = polished.run()["history"]
    assert calls and calls[0] == (7, 0)  # round 1 (step 0) always has a new best flight; seed + round

    def rounds(entries):
        return [{k: v for k, v in e.items() if k not in ("seconds", "polished_total_actions")} for e in entries]

    assert rounds(history) == rounds(summary["history"])
    assert all(e["polished_total_actions"] == e["search_best_total_actions"] for e in history)


def test_a_checkpoint_from_before_tune_mode_resumes_as_the_shared_network(tmp_path):
    from uavswarm.algorithms.generalist.trainer import refuse_other_config

    cfg = config_from_dict(base_values(tune_map="paper-6x6-3uav", init=""))
    saved = {k: v for k, v in dataclasses.asdict(cfg).items() if k != "tune_mode"}
    refuse_other_config(saved, cfg, tmp_path / "checkpoint.pt")  # global: the same run
    with pytest.raises(UavswarmError, match="differs in tune_mode"):
        refuse_other_config(saved, dataclasses.replace(cfg, tune_mode="local"), tmp_path / "checkpoint.pt")


def test_a_checkpoint_from_before_tune_polish_resumes_without_the_polish(tmp_path):
    """Such a run never polished: a search fine-tuning resumes it with tune_polish=0 only (with the
    polish its rounds would differ); a run that does not fine-tune by search ignores the key."""
    from uavswarm.algorithms.generalist.trainer import refuse_other_config

    path = tmp_path / "checkpoint.pt"
    tuning = config_from_dict(base_values(tune_map="paper-6x6-3uav", init="", tune_polish=1000))
    saved = {k: v for k, v in dataclasses.asdict(tuning).items() if k != "tune_polish"}
    with pytest.raises(UavswarmError, match="differs in tune_polish"):
        refuse_other_config(saved, tuning, path)
    refuse_other_config(saved, dataclasses.replace(tuning, tune_polish=0), path)
    training = config_from_dict(base_values(tune_polish=1000))  # the DQN stage on random maps
    refuse_other_config({k: v for k, v in dataclasses.asdict(training).items() if k != "tune_polish"}, training, path)


def test_expert_iteration_imitates_the_searchs_best_flights_keeps_the_best_weights_and_resumes(tmp_path, checkpoint):
    """``method=expert``: every map's best flight is a whole coverage of that map, stored in the
    memory move for move; the kept weights fly the validation map as their evaluation says, and
    no worse than the starting weights; the same run twice, and a run stopped after map 2 and
    resumed, give the same history and weights."""
    from uavswarm.algorithms.generalist.expert import EXPERT_MAPS, ExpertIteration
    from uavswarm.rl.stopping import RunInterruptedError

    values = base_values(init=str(checkpoint), method="expert", expert_maps=4, expert_flights=5,
                         expert_updates=6, expert_eval_every=2, buffer_size=2000)  # fmt: skip
    cfg = config_from_dict(values)
    run = ExpertIteration(cfg, tmp_path / "a")
    summary = run.run()
    rounds = [e for e in summary["history"] if "free_cells" in e]
    evaluations = [e for e in summary["history"] if "validation_actions_per_cell" in e]
    assert [e["step"] for e in rounds] == [1, 2, 3, 4] and [e["step"] for e in evaluations] == [0, 2, 4]
    # the memory holds the best flights one after the other: each covers its map in its length
    teacher = run.memory.storage.get(list(range(len(run.memory))))["teacher"].tolist()
    maps = TrainingMaps(cfg.seed, cfg.min_size, cfg.max_size, cfg.max_uavs, cfg.max_density, EXPERT_MAPS)
    assert maps(0).grid != TrainingMaps(cfg.seed, cfg.min_size, cfg.max_size, cfg.max_uavs, cfg.max_density)(0).grid
    at = 0
    for k, entry in enumerate(rounds):
        layout = maps(k)
        assert (entry["free_cells"], entry["uavs"]) == (layout.free_cells, len(layout.starts))
        length = round(entry["search_per_cell"] * layout.free_cells)
        assert entry["search_per_cell"] <= entry["greedy_per_cell"]
        actions, at = teacher[at : at + length], at + length
        n = len(layout.starts)
        flown = replay(layout, [actions[i::n] for i in range(n)])
        assert flown.covered and flown.total_actions == length
    assert at == len(run.memory)
    kept, info = load_weights(tmp_path / "a" / "generalist.pt")
    assert summary["best_validation_actions_per_cell"] == min(e["validation_actions_per_cell"] for e in evaluations)
    assert summary["best_validation_actions_per_cell"] <= evaluations[0]["validation_actions_per_cell"]
    layout = case(info["validation"][0]["case"]).layout()
    assert fly_policy(kept, layout)[0].total_actions == info["validation"][0]["total_actions"]
    assert not (tmp_path / "a" / "checkpoint.pt").exists()

    assert ExpertIteration(cfg, tmp_path / "b").run()["history"] == summary["history"]
    stopped = ExpertIteration(cfg, tmp_path / "c")
    one_round = stopped.round

    def interrupted():  # a SIGTERM during map 2
        if stopped.step == 1:
            stopped.stop_signal = 15
        return one_round()

    stopped.round = interrupted
    with pytest.raises(RunInterruptedError, match="after map 2"):
        stopped.run()
    resumed = ExpertIteration(cfg, tmp_path / "c")
    assert resumed.step == 2
    assert resumed.run()["history"] == summary["history"]
    assert_same_weights(run.net, resumed.net)


def test_the_expert_command_and_its_bad_input(tmp_path, checkpoint):
    out = tmp_path / "expert"
    args = [f"init={checkpoint}", "method=expert", "expert_maps=2", "expert_flights=3", "expert_updates=2",
            "max_size=6", "eval_maps=1", "batch_size=8", "progress=false"]  # fmt: skip
    done = generalist(*args, f"out={out}")
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "training.json").read_text())
    assert summary["steps"] == 2 and f"{summary['best_validation_actions_per_cell']:.3f}" in done.stdout
    for bad_args, words in [
        (["method=anneal"], "method must be one of dqn, expert"),
        ([f"init={checkpoint}", "method=expert", "tune_map=paper-5x5-1uav"], "leave tune_map empty"),
        (["method=expert"], "set init=FILE"),
    ]:
        bad = generalist(*bad_args, f"out={tmp_path / 'bad'}")
        assert bad.returncode == 2 and words in bad.stderr and bad.stderr.count("\n") == 1, bad.stderr
    assert not (tmp_path / "bad" / "training.json").exists()
