"""Run folders: every distinct configuration gets its own, one writer at a time, and a folder of
another configuration is never skipped silently or overwritten."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from uavswarm.algorithms.paper.algorithm import PaperAlgorithm
from uavswarm.errors import UavswarmError
from uavswarm.rl import experiment
from uavswarm.rl.outputs import config_record
from uavswarm.rl.run_lock import LOCK_FILE, RunLock
from uavswarm.train import finished_results

from conftest import make_config

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}
TINY = ("map=5x5", "uavs=1", "episodes=1", "max_cycles=30", "seeds=[0]", "progress=false")


def train(*args):
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.train", *args], cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600
    )


def learning_rates(sweep_dir: Path) -> list[float]:
    return sorted(json.loads(p.read_text())["config"]["model"]["lr"] for p in sweep_dir.glob("*/results.json"))


JOBLIB = ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]


@pytest.mark.parametrize("launcher", [pytest.param([], marks=pytest.mark.slow), JOBLIB], ids=["basic", "joblib"])
def test_a_sweep_over_a_key_outside_the_folder_name_keeps_every_job(tmp_path, launcher):
    sweep = tmp_path / "lr-sweep"
    proc = train("-m", "model.lr=0.01,0.05", *TINY, *launcher, f"hydra.sweep.dir={sweep}")
    assert proc.returncode == 0, proc.stderr
    assert "skipping" not in proc.stdout
    assert learning_rates(sweep) == [0.01, 0.05]
    before = sorted((p, p.read_text()) for p in sweep.glob("*/results.json"))
    again = train("-m", "model.lr=0.01,0.05", *TINY, *launcher, f"hydra.sweep.dir={sweep}")
    assert again.returncode == 0 and again.stdout.count("skipping") == 2  # a rerun resumes: nothing left to do
    assert sorted((p, p.read_text()) for p in sweep.glob("*/results.json")) == before


def test_a_finished_folder_of_another_config_is_refused(tmp_path):
    cfg = make_config(*TINY)
    results = experiment.train(cfg, tmp_path, PaperAlgorithm)
    assert finished_results(tmp_path, config_record(cfg)) == json.loads(json.dumps(results))
    other = config_record(make_config(*TINY, "model.lr=0.05"))
    message = f"{tmp_path / 'results.json'} holds a run of another configuration (differs in model)"
    with pytest.raises(UavswarmError, match=re.escape(message)):
        finished_results(tmp_path, other)
    text = (tmp_path / "results.json").read_text()
    (tmp_path / "results.json").write_text(text[: len(text) // 2])  # truncated
    with pytest.raises(UavswarmError, match=r"delete it to train again$"):
        finished_results(tmp_path, config_record(cfg))


def test_a_live_writer_holds_the_folder(tmp_path):
    (tmp_path / LOCK_FILE).write_text(str(os.getppid()))  # a live process that is not this one
    with pytest.raises(UavswarmError, match=f"being trained into by process {os.getppid()}"), RunLock(tmp_path):
        pass
    assert (tmp_path / LOCK_FILE).read_text() == str(os.getppid())  # not taken from it


def test_a_dead_writers_lock_is_taken_over_and_released(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (tmp_path / LOCK_FILE).write_text(dead.stdout.strip())
    with RunLock(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text() == str(os.getpid())
    assert not (tmp_path / LOCK_FILE).exists()
