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


def run_case(name: str, out: Path) -> dict:
    cfg = make_config(*CASES[name])
    return train(cfg, out, learner(cfg.kind).algorithm_class())


@pytest.mark.parametrize("name", sorted(CASES))
def test_training_matches_the_snapshot(name, tmp_path):
    expected = json.loads((DATA / f"{name}.json").read_text())
    results = json.loads(json.dumps(run_case(name, tmp_path)))  # as written to results.json
    assert results["runs"] == expected["runs"]
    assert results["summary"] == expected["summary"]
    assert results["map"] == expected["map"]
    assert results["config"].pop("algorithm") == expected["config"]["model"].pop("kind", "paper")
    assert results["config"] == expected["config"]


@pytest.mark.parametrize("planner", ["optimal", "greedy", "partition", "boustrophedon"])
def test_plan_matches_the_snapshot(planner):
    expected = json.loads((DATA / f"plan_{planner}.json").read_text())
    plan = plan_to_dict(make_plan(load_map("9x9", 3), planner))
    for figures in (plan, expected):
        figures.pop("seconds")
    # the gap is new since the snapshot: value over bound, minus one
    assert plan.pop("gap") == pytest.approx(expected["total_actions"] / expected["bound"] - 1)
    assert plan == expected
