"""Behaviour snapshot: a fixed set of small runs gives exactly the results recorded before the
code was reorganised into rooms (``tests/data/behaviour/``, written by the earlier flat layout).

Training runs compare every episode record, the best and greedy flights and the summary;
``config`` is compared apart from the learner's kind, which moved from ``model.kind`` (the
DQN's only) to ``algorithm`` (every run's). Plans compare
every figure but the wall-clock ``seconds``.
"""

import json
from pathlib import Path

import pytest

from uavswarm.algorithms import learner
from uavswarm.planners import make_plan
from uavswarm.planners.plan_file import plan_to_dict
from uavswarm.rl.experiment import train
from uavswarm.task.maps import load_map

from conftest import make_config

DATA = Path(__file__).parent / "data" / "behaviour"
PAPER = ("map=5x5", "uavs=2", "seeds=[0,1]", "episodes=2", "max_cycles=60")
CASES = {
    "proposed_local": (*PAPER, "model=proposed", "mode=local"),
    "proposed_global": (*PAPER, "model=proposed", "mode=global"),
    "puente2022_local": (*PAPER, "model=puente2022", "mode=local"),
    "puente2022_global": (*PAPER, "model=puente2022", "mode=global"),
    "textbook_local": (*PAPER, "model=proposed", "mode=local", "fidelity=textbook"),
    "textbook_global": (*PAPER, "model=proposed", "mode=global", "fidelity=textbook"),
    "dqn_global": (
        "model=dqn",
        "map=6x6",
        "uavs=2",
        "mode=global",
        "seeds=[0,1]",
        "model.frames=200",
        "model.eval_every=100",
        "model.learning_starts=50",
        "model.envs_per_seed=4",
        "max_cycles=60",
    ),
}


# textbook fidelity's training amplifies a last-bit difference in a loss into other actions
CHAOTIC = ("textbook_local", "textbook_global")


def run_case(name: str, out: Path) -> dict:
    cfg = make_config(*CASES[name])
    return train(cfg, out, learner(cfg.kind).algorithm_class())


@pytest.fixture(scope="module")
def results_of(tmp_path_factory):
    """Each case's results (as written to results.json), trained once per test session."""
    cache: dict[str, dict] = {}

    def results(name: str) -> dict:
        if name not in cache:
            cache[name] = json.loads(json.dumps(run_case(name, tmp_path_factory.mktemp(name))))
        return cache[name]

    return results


def without_losses(runs: list[dict]) -> list[dict]:
    return [{**run, "episodes": [{k: v for k, v in e.items() if k != "loss"} for e in run["episodes"]]} for run in runs]


def losses(runs: list[dict]) -> list[float | None]:
    return [e["loss"] for run in runs for e in run["episodes"]]


def assert_losses_close(actual: list[float | None], expected: list[float | None]) -> None:
    """The same episodes without a loss (``None``: textbook's diverged ones), the rest to 1%."""
    assert [a is None for a in actual] == [e is None for e in expected]
    numbers = [a for a in actual if a is not None]
    assert numbers == pytest.approx([e for e in expected if e is not None], rel=1e-2)


@pytest.mark.parametrize("name", sorted(CASES))
def test_training_matches_the_snapshot(name, results_of):
    """Every record exactly, the losses to 1%: float32 kernels of other CPUs round differently in
    the last bits, which the updates carry into the losses (measured: 1e-8 relative in the
    paper's learner, 8e-4 in the DQN's after 200 frames) and into nothing else. Textbook fidelity's
    runs are compared only where ``proposed_local``'s losses are the snapshot's to the bit (a
    CPU that rounds as the snapshot's did): elsewhere its training turns that rounding into
    other actions."""
    expected = json.loads((DATA / f"{name}.json").read_text())
    if name in CHAOTIC:
        canary = json.loads((DATA / "proposed_local.json").read_text())
        if losses(results_of("proposed_local")["runs"]) != losses(canary["runs"]):
            pytest.skip("this CPU's float32 kernels round differently from the snapshot's, which textbook amplifies")
    results = results_of(name)
    assert without_losses(results["runs"]) == without_losses(expected["runs"])
    assert_losses_close(losses(results["runs"]), losses(expected["runs"]))
    assert results["summary"] == expected["summary"]
    assert results["map"] == expected["map"]
    config = dict(results["config"])
    assert config.pop("algorithm") == expected["config"]["model"].pop("kind", "paper")
    assert config == expected["config"]


@pytest.mark.parametrize("planner", ["optimal", "greedy", "partition", "boustrophedon"])
def test_plan_matches_the_snapshot(planner):
    expected = json.loads((DATA / f"plan_{planner}.json").read_text())
    plan = plan_to_dict(make_plan(load_map("9x9", 3), planner))
    for figures in (plan, expected):
        figures.pop("seconds")
    # the gap is new since the snapshot: value over bound, minus one
    assert plan.pop("gap") == pytest.approx(expected["total_actions"] / expected["bound"] - 1)
    assert plan == expected
