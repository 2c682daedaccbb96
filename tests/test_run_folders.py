"""Run folders: every distinct configuration gets its own, one writer at a time, and a folder of
another configuration is never skipped silently or overwritten."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from uavswarm.errors import UavswarmError
from uavswarm.rl.run_lock import LOCK_FILE, RunLock

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}
TINY = ("map=5x5", "uavs=1", "episodes=1", "max_cycles=30", "seeds=[0]", "progress=false")


def train(*args):
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.train", *args], cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600
    )


def learning_rates(sweep_dir: Path) -> list[float]:
    return sorted(json.loads(p.read_text())["config"]["model"]["lr"] for p in sweep_dir.glob("*/results.json"))


@pytest.mark.parametrize(
    "launcher", [[], ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]], ids=["basic", "joblib"]
)
def test_a_sweep_over_a_key_outside_the_folder_name_keeps_every_job(tmp_path, launcher):
    sweep = tmp_path / "lr-sweep"
    proc = train("-m", "model.lr=0.01,0.05", *TINY, *launcher, f"hydra.sweep.dir={sweep}")
    assert proc.returncode == 0, proc.stderr
    assert "skipping" not in proc.stdout
    assert learning_rates(sweep) == [0.01, 0.05]
    again = train("-m", "model.lr=0.01,0.05", *TINY, *launcher, f"hydra.sweep.dir={sweep}")
    assert again.returncode == 0 and again.stdout.count("skipping") == 2


def test_a_finished_folder_of_another_config_is_refused(tmp_path):
    out = tmp_path / "run"
    assert train(*TINY, f"hydra.run.dir={out}").returncode == 0
    before = (out / "results.json").read_text()
    other = train(*TINY, "model.lr=0.05", f"hydra.run.dir={out}")
    assert other.returncode == 2
    assert other.stderr.strip().splitlines() == [
        f"error: {out / 'results.json'} holds a run of another configuration (differs in model); "
        "choose another run directory"
    ]
    assert (out / "results.json").read_text() == before
    (out / "results.json").write_text(before[: len(before) // 2])  # truncated
    broken = train(*TINY, f"hydra.run.dir={out}")
    lines = broken.stderr.strip().splitlines()
    assert broken.returncode == 2 and len(lines) == 1 and lines[0].endswith("delete it to train again")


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
