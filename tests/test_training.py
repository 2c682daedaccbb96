"""The training loop end to end (in-process): seed independence, determinism, the results
schema with replayable plans, and the wiring of the loop-level fidelity switches."""

import pytest
import torch

from uavswarm.algorithms.paper.algorithm import PaperAlgorithm
from uavswarm.algorithms.paper.learner import PaperLearner
from uavswarm.results import read_results
from uavswarm.rl.experiment import train
from uavswarm.rl.nets import load_swarm
from uavswarm.task.replay import replay

from conftest import make_config

TINY = ("map=5x5", "uavs=2", "max_cycles=80")


def run(tmp_path, name, *overrides):
    out = tmp_path / name
    return train(make_config(*TINY, *overrides), out, PaperAlgorithm), out


@pytest.mark.parametrize("mode", ["local", "global"])
def test_a_seed_alone_equals_the_same_seed_in_a_batch(tmp_path, mode):
    alone, out_a = run(tmp_path, "alone", f"mode={mode}", "seeds=[3]", "episodes=3")
    batched, out_b = run(tmp_path, "batched", f"mode={mode}", "seeds=[0,1,2,3,4]", "episodes=3")
    a, b = alone["runs"][0], batched["runs"][3]
    assert a["seed"] == b["seed"] == 3
    for ea, eb in zip(a["episodes"], b["episodes"]):
        assert {k: v for k, v in ea.items() if k not in ("return", "loss")} == {
            k: v for k, v in eb.items() if k not in ("return", "loss")
        }
        assert ea["return"] == pytest.approx(eb["return"], rel=1e-6)
        assert ea["loss"] == pytest.approx(eb["loss"], rel=1e-4)
    assert a["best"] == b["best"] and a["eval"] == b["eval"]
    net_a, _ = load_swarm(out_a / "networks.pt")
    net_b, _ = load_swarm(out_b / "networks.pt")
    m = net_a.mlp.nets_per_seed
    # the same updates, rounded apart by batched float32 kernels (up to 1.5e-4 on some CPUs, weights of 0.1-0.4)
    for pa, pb in zip(net_a.parameters(), net_b.parameters()):
        assert torch.allclose(pa[0:m], pb[3 * m : 4 * m], atol=1e-3)
    # and the other seeds really are different runs
    assert batched["runs"][0]["episodes"] != batched["runs"][3]["episodes"]


def test_the_same_config_gives_the_same_results(tmp_path):
    first, _ = run(tmp_path, "one", "seeds=[0,1]", "episodes=2", "mode=global", "model=puente2022")
    second, _ = run(tmp_path, "two", "seeds=[0,1]", "episodes=2", "mode=global", "model=puente2022")
    assert first == second


def test_results_schema_and_plans_replay_exactly(tmp_path):
    results, out = run(tmp_path, "r", "seeds=[0,1]", "episodes=3")
    assert read_results(out) == results
    assert set(results) == {"config", "map", "runs", "summary"}
    grid = [".....", ".#.#.", ".....", ".#.#.", "....."]
    assert results["map"] == {"name": "5x5", "grid": grid, "starts": [[0, 0]] * 2}
    layout = make_config(*TINY).layout
    for run_ in results["runs"]:
        assert [e["episode"] for e in run_["episodes"]] == [0, 1, 2]
        eps = [e["epsilon"] for e in run_["episodes"]]
        assert eps == pytest.approx([0.49, 0.49 * 0.93, 0.49 * 0.93**2])
        for e in run_["episodes"]:
            assert set(e) == {
                "episode",
                "total_actions",
                "cycles",
                "covered",
                "coverage",
                "invalid_actions",
                "return",
                "epsilon",
                "loss",
            }
            assert e["covered"] == (e["coverage"] == 1.0)
            assert e["cycles"] <= 80 and (e["covered"] or e["cycles"] == 80)
            assert 2 * (e["cycles"] - 1) < e["total_actions"] <= 2 * e["cycles"]
        best = run_["best"]
        if best is not None:
            covered = [e for e in run_["episodes"] if e["covered"]]
            assert best["total_actions"] == min(e["total_actions"] for e in covered)
            flown = replay(layout, best["actions"], max_cycles=80)
            assert flown.covered and flown.total_actions == best["total_actions"]
        flown = replay(layout, run_["eval"]["actions"], max_cycles=80)
        assert flown.total_actions == run_["eval"]["total_actions"]
        assert flown.covered == run_["eval"]["covered"]
    done = [r["best"]["total_actions"] for r in results["runs"] if r["best"]]
    assert results["summary"]["best_total_actions"]["n"] == len(done)
    assert (out / "paths.png").stat().st_size > 0
    assert sorted(p.name for p in (out / "tensorboard").iterdir()) == ["seed_0", "seed_1"]


def test_switch_global_net_reset_recreates_the_global_network_after_each_episode(tmp_path, monkeypatch):
    calls = []
    original = PaperLearner.recreate

    def spy(self, rows):
        calls.append(rows.clone())
        original(self, rows)

    monkeypatch.setattr(PaperLearner, "recreate", spy)
    run(tmp_path, "g", "mode=global", "seeds=[0,1]", "episodes=3")
    assert sum(int(r.sum()) for r in calls) == 2 * 2  # after episodes 0 and 1 of each seed, not the last
    calls.clear()
    run(tmp_path, "never", "mode=global", "seeds=[0,1]", "episodes=3", "fidelity.global_net_reset=never")
    run(tmp_path, "local", "mode=local", "seeds=[0,1]", "episodes=3")
    assert calls == []


def test_switch_global_memory_collective_memory_only_in_global_mode():
    def collective(*overrides):
        return PaperAlgorithm(make_config(*TINY, *overrides)).memories.collective

    assert not collective("mode=global")
    assert collective("mode=global", "fidelity.global_memory=collective")
    assert not collective("mode=local", "fidelity.global_memory=collective")


def test_switch_uav_identity_own_plane_gives_four_input_planes():
    cfg = make_config(*TINY, "fidelity.uav_identity=own_plane")
    algorithm = PaperAlgorithm(cfg)
    assert algorithm.env.n_planes == 4
    assert algorithm.qnet.mlp.sizes[0] == 4 * 25


def test_switch_next_state_changes_the_run(tmp_path):
    own, _ = run(tmp_path, "own", "seeds=[0]", "episodes=2")
    after, _ = run(tmp_path, "after", "seeds=[0]", "episodes=2", "fidelity.next_state=after_cycle")
    assert own["runs"][0]["episodes"][0]["loss"] != after["runs"][0]["episodes"][0]["loss"]
    assert not PaperAlgorithm(make_config(*TINY, "fidelity.next_state=after_cycle")).env.solo_observation


def test_textbook_fidelity_trains(tmp_path):
    results, _ = run(tmp_path, "t", "seeds=[0]", "episodes=2", "fidelity=textbook", "mode=global")
    assert len(results["runs"][0]["episodes"]) == 2


def test_the_shared_network_fits_after_each_stored_transition(tmp_path, monkeypatch):
    """With the textbook next state a cycle's transitions arrive together; still store, fit, store, fit."""
    sizes = []
    original = PaperLearner.update

    def spy(self, batch, mask, rows):
        sizes.append(int(mask[0].sum()))
        return original(self, batch, mask, rows)

    monkeypatch.setattr(PaperLearner, "update", spy)
    run(
        tmp_path,
        "c",
        "mode=global",
        "seeds=[0]",
        "episodes=1",
        "max_cycles=5",
        "fidelity.global_memory=collective",
        "fidelity.next_state=after_cycle",
    )
    assert sizes == list(range(1, 11))  # 5 cycles x 2 UAVs into one collective memory
