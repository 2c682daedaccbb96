"""``python -m uavswarm.train`` as a user runs it: outputs, summary, and one-line errors.

The real command runs a tiny training of each learner (the paper's rerun too: it is skipped) and
one bad map file; the other bad inputs go through the entry point's checks in-process (every run
of the command pays seconds of imports).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from uavswarm.cli import check_group_choices
from uavswarm.errors import UavswarmError, exit_on_user_error
from uavswarm.train import GROUPS

from conftest import make_config

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}


def train(*args, cwd=ROOT):
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.train", *args], cwd=cwd, env=ENV, capture_output=True, text=True, timeout=600
    )


def test_tiny_run_writes_every_artifact(tmp_path):
    out = tmp_path / "run"
    proc = train("map=5x5", "uavs=2", "seeds=[0,1]", "episodes=2", "max_cycles=60", "progress=false",
                 f"hydra.run.dir={out}")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    results = json.loads((out / "results.json").read_text())
    assert [r["seed"] for r in results["runs"]] == [0, 1]
    assert results["config"]["mode"] == "local" and results["config"]["fidelity"]["td_target"] == "argmax_index"
    assert json.loads((out / "timing.json").read_text())["train_seconds"] > 0
    for name in ["networks.pt", "paths.png", "tensorboard/seed_0", "tensorboard/seed_1"]:
        assert (out / name).exists(), name
    events = list((out / "tensorboard" / "seed_0").rglob("events.out.tfevents*"))
    assert events
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(out / "tensorboard" / "seed_0"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    for tag in ["train/total_actions", "train/coverage", "train/return", "train/epsilon", "train/loss",
                "train/invalid_actions", "time/agent_steps_per_s"]:  # fmt: skip
        assert tag in tags, tag
    assert len(acc.Scalars("train/total_actions")) == 2
    assert "seed" in proc.stdout and "best total actions" in proc.stdout
    before = (out / "results.json").read_text()
    again = train("map=5x5", "uavs=2", "seeds=[0,1]", "episodes=2", "max_cycles=60", "progress=false",
                  f"hydra.run.dir={out}")  # fmt: skip
    assert again.returncode == 0 and "skipping" in again.stdout
    assert (out / "results.json").read_text() == before


def test_tiny_dqn_run_logs_greedy_evaluations(tmp_path):
    out = tmp_path / "dqn"
    proc = train("model=dqn", "map=5x5", "uavs=2", "mode=global", "seeds=[0,1]", "model.frames=120",
                 "model.eval_every=60", "model.learning_starts=50", "model.envs_per_seed=4", "max_cycles=60",
                 "progress=false", f"hydra.run.dir={out}")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["model"]["name"] == "dqn" and results["config"]["model"]["envs_per_seed"] == 4
    for run in results["runs"]:
        assert {"total_actions", "covered", "coverage", "actions", "cycle"} <= set(run["eval"])
        assert [e["episode"] for e in run["episodes"]] == list(range(len(run["episodes"])))
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(out / "tensorboard" / "seed_1"))
    acc.Reload()
    assert [e.step for e in acc.Scalars("eval/total_actions")] == [60, 120]
    assert len(acc.Scalars("eval/coverage")) == 2 and "train/total_actions" in acc.Tags()["scalars"]
    from uavswarm.rl.nets import load_swarm

    qnet, meta = load_swarm(out / "networks.pt")
    assert meta["view"] == [5, 5] and meta["identity"] and qnet.mlp.sizes[0] == 3 * 9 * 9 + 2


def entry_point_checks(*args: str):
    """What ``python -m uavswarm.train ARGS`` checks before it trains: the config-group choices on
    the command line, then the composed config; a user error is one stderr line and exit 2."""
    check_group_choices(list(args), GROUPS)
    try:
        return make_config(*args)
    except UavswarmError as error:
        exit_on_user_error(error)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["uavs=0"], "uavs must be a positive integer"),
        (["mode=foo"], "unknown mode 'foo'"),
        (["model=foo"], "unknown model 'foo'"),
        (["map=10x10"], "unknown map '10x10'"),
        (["map=file", "map.path=/no/such/map.txt"], "map file not found"),
        (["fidelity.td_target=bogus"], "fidelity.td_target must be"),
        (["episodes=zero"], "episodes must be an integer"),
        (["model=dqn", "model.view=bogus"], "model.view must be egocentric or absolute"),
        (["model=dqn", "model.own_position_plane=false"], "it needs model.own_position_plane=true"),
        (["model=dqn", "model.envs_per_seed=0"], "model.envs_per_seed"),
        (["model=dqn", "model.team_reward=maybe"], "model.team_reward must be true or false"),
        (["+sweep=dqn", "map=9x9", "budget_rule.above=foo"], "budget_rule.above must be an integer, got 'foo'"),
        (["+sweep=dqn", "map=9x9", "+budget_rule.large.lr=0.1"], "budget_rule.large may set only"),
        (["+sweep=dqn", "map=9x9", "~budget_rule"], "budget_rule must have the keys"),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(capsys, args, message):
    with pytest.raises(SystemExit) as info:
        entry_point_checks(*args)
    assert info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines


def test_good_input_passes_the_entry_point_checks(capsys):
    cfg = entry_point_checks("map=5x5", "uavs=2", "mode=global", "seeds=[0,1]")
    assert (cfg.layout.name, cfg.n_uavs, cfg.seeds) == ("5x5", 2, [0, 1])
    cfg = entry_point_checks("model=dqn", "map=6x6", "mode=global", "model.envs_per_seed=2")
    assert (cfg.kind, cfg.model.envs_per_seed, cfg.layout.free_cells) == ("dqn", 2, 28)
    assert capsys.readouterr().err == ""


def test_malformed_map_file_is_one_line_and_exit_2_keeping_earlier_outputs(tmp_path):
    bad = tmp_path / "field.txt"
    bad.write_text("..x\n...\n")
    out = tmp_path / "earlier"
    out.mkdir()
    (out / "results.json").write_text("{}")
    proc = train("map=file", f"map.path={bad}", f"hydra.run.dir={out}")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "unknown character 'x'" in lines[0], proc.stderr
    assert (out / "results.json").read_text() == "{}"
