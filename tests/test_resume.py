"""Checkpoints and resume: a run killed mid-way and resumed writes the same ``results.json`` as
an uninterrupted run; checkpoints load without running code; a checkpoint of another
configuration is refused."""

import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from uavswarm.algorithms import learner
from uavswarm.errors import UavswarmError
from uavswarm.rl.checkpoint import CHECKPOINT_FILE, load_checkpoint
from uavswarm.rl.experiment import Experiment, train
from uavswarm.rl.nets import load_swarm

from conftest import make_config

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}
PAPER = ("map=5x5", "uavs=2", "seeds=[0,1]", "episodes=3", "max_cycles=60")
DQN = (
    "model=dqn",
    "map=5x5",
    "uavs=2",
    "seeds=[0,1]",
    "model.frames=120",
    "model.eval_every=40",
    "model.learning_starts=30",
    "model.envs_per_seed=4",
    "max_cycles=60",
)
CASES = {
    "paper_local": (*PAPER, "mode=local"),
    "paper_global": (*PAPER, "mode=global"),
    "puente2022_global": (*PAPER, "mode=global", "model=puente2022"),  # RMSprop's state
    "dqn_local": (*DQN, "mode=local"),
    "dqn_global": (*DQN, "mode=global"),
}


def as_json(results: dict) -> dict:
    return json.loads(json.dumps(results))


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_run_resumed_from_a_checkpoint_equals_an_uninterrupted_run(tmp_path, name):
    cfg = make_config(*CASES[name])
    cls = learner(cfg.kind).algorithm_class()
    uninterrupted = train(cfg, tmp_path / "whole", cls)
    first = Experiment(cfg, cls(cfg), tmp_path / "split")
    first.run(max_steps=70 * first.algorithm.steps_per_cycle)  # mid-episode, mid-training
    first.save()
    first.collector.shutdown()
    second = Experiment(cfg, cls(cfg), tmp_path / "split")  # fresh objects, state from the file
    assert second.step == first.step
    second.run()
    assert as_json(second.finish()) == as_json(uninterrupted)
    assert not (tmp_path / "split" / CHECKPOINT_FILE).exists()  # gone once results.json is written


def command(*overrides, out):
    return [sys.executable, "-m", "uavswarm.train", *overrides, "progress=false", f"hydra.run.dir={out}"]


def start_and_stop_after_a_checkpoint(args, out: Path, sig: int) -> subprocess.CompletedProcess:
    proc = subprocess.Popen(
        command(*args, out=out), cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 300
    while not (out / CHECKPOINT_FILE).exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=300)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


@pytest.mark.parametrize(
    "args",
    [
        (*PAPER, "max_cycles=80", "mode=global", "checkpoint_every=20"),
        (*DQN, "model.frames=160", "mode=local", "checkpoint_every=20"),
    ],
    ids=["paper_global", "dqn_local"],
)
def test_sigkill_then_the_same_command_resumes_to_the_same_results(tmp_path, args):
    killed = start_and_stop_after_a_checkpoint(args, tmp_path / "run", signal.SIGKILL)
    assert killed.returncode == -signal.SIGKILL
    assert not (tmp_path / "run" / "results.json").exists()  # killed mid-way
    resumed = subprocess.run(command(*args, out=tmp_path / "run"), cwd=ROOT, env=ENV, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming from" in resumed.stdout
    cfg = make_config(*args)
    expected = as_json(train(cfg, tmp_path / "whole", learner(cfg.kind).algorithm_class()))
    assert json.loads((tmp_path / "run" / "results.json").read_text()) == expected
    # TensorBoard holds every episode once: the steps the killed process logged after its last
    # checkpoint are not doubled
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(tmp_path / "run" / "tensorboard" / "seed_0"))
    events.Reload()
    steps = [e.step for e in events.Scalars("train/total_actions")]
    assert steps == list(range(len(expected["runs"][0]["episodes"])))


def test_sigterm_saves_a_checkpoint_and_stops_with_one_line(tmp_path):
    args = (*PAPER, "episodes=30", "max_cycles=100", "mode=local", "checkpoint_every=10")
    stopped = start_and_stop_after_a_checkpoint(args, tmp_path / "run", signal.SIGTERM)
    assert stopped.returncode == 128 + signal.SIGTERM
    lines = stopped.stderr.strip().splitlines()
    assert len(lines) == 1 and "stopped by SIGTERM" in lines[0] and "resume" in lines[0], stopped.stderr
    state = load_checkpoint(tmp_path / "run" / CHECKPOINT_FILE)
    assert state["step"] > 0 and not (tmp_path / "run" / "results.json").exists()


def test_a_checkpoint_of_another_configuration_is_refused(tmp_path):
    cfg = make_config(*CASES["paper_local"])
    cls = learner(cfg.kind).algorithm_class()
    run = Experiment(cfg, cls(cfg), tmp_path)
    run.run(max_steps=5)
    run.save()
    events = sorted(p.name for p in (tmp_path / "tensorboard").rglob("events.out.tfevents*"))
    other = make_config(*CASES["paper_local"], "model.lr=0.05")
    with pytest.raises(UavswarmError, match=r"another configuration \(differs in model.lr\)"):
        Experiment(other, cls(other), tmp_path)
    # the refused run touched nothing of the earlier one
    assert sorted(p.name for p in (tmp_path / "tensorboard").rglob("events.out.tfevents*")) == events
    assert events and (tmp_path / CHECKPOINT_FILE).exists()


class RunsCode:
    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("name", [CHECKPOINT_FILE, "networks.pt"])
def test_a_crafted_pickle_runs_no_code(tmp_path, name):
    marker = tmp_path / "pwned"
    payload = RunsCode()
    payload.marker = marker
    path = tmp_path / name
    torch.save({"format": 1, "step": payload}, path)  # a pickle whose loading calls os.system
    with pytest.raises((UavswarmError, pickle.UnpicklingError)):
        load_checkpoint(path) if name == CHECKPOINT_FILE else load_swarm(path)
    assert not marker.exists()


@pytest.mark.parametrize("text", ["epochs: 10\n", "", "\x80\x02garbage"])
def test_a_file_torch_did_not_write_is_one_error(tmp_path, text):
    """A text file (torch's unpickler raises a KeyError on it), an empty one, a cut pickle."""
    path = tmp_path / CHECKPOINT_FILE
    path.write_text(text)
    with pytest.raises(UavswarmError, match=r"not a readable checkpoint \(.*\); delete it to start afresh"):
        load_checkpoint(path)
