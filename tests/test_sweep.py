"""The paper's sweep: its Hydra configs expand to the grid, the launchers run it, reruns skip."""

import importlib.util
import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from uavswarm.algorithms.dqn.config import RULE_KEYS, sized_budget
from uavswarm.analysis.sweep import JobKey, paper_grid
from uavswarm.errors import UavswarmError

ROOT = Path(__file__).resolve().parent.parent
CONF = ROOT / "conf"
ENV = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}


def has(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def compose_full(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=overrides, return_hydra_config=True)


def sweep_jobs(sweep: str, extra: list[str] = ()) -> list[list[str]]:
    """The jobs' override lists, expanded as Hydra's basic sweeper expands them."""
    params = compose_full([f"+sweep={sweep}"]).hydra.sweeper.params
    arguments = [f"{k}={v}" for k, v in params.items()] + list(extra)
    overrides = OverridesParser.create().parse_overrides(arguments)
    return BasicSweeper.split_arguments(overrides, None)[0]


def job_config(job: list[str], sweep: str):
    cfg = compose_full([*job, f"+sweep={sweep}"])
    key = JobKey(cfg.map.name, cfg.uavs, cfg.mode.name, cfg.model.name)
    OmegaConf.resolve(cfg.hydra.sweep)
    return key, cfg


@pytest.mark.parametrize(
    ("sweep", "seeds", "episodes", "max_cycles", "sweep_dir"),
    [("paper", [0, 1, 2, 3, 4], 30, 1000, "outputs/paper"), ("paper_quick", [0, 1, 2], 4, 200, "outputs/paper-quick")],
)
def test_sweep_configs_expand_to_the_paper_grid(sweep, seeds, episodes, max_cycles, sweep_dir):
    jobs = sweep_jobs(sweep)
    assert len(jobs) == 50
    keys, subdirs = [], set()
    for job in jobs:
        key, cfg = job_config(job, sweep)
        keys.append(key)
        subdirs.add(cfg.hydra.sweep.subdir)
        assert re.fullmatch(rf"{re.escape(key.label)}_[0-9a-f]{{8}}", cfg.hydra.sweep.subdir)  # label, config id
        assert cfg.hydra.sweep.dir == sweep_dir
        assert (list(cfg.seeds), cfg.episodes, cfg.max_cycles) == (seeds, episodes, max_cycles)
        assert cfg.threads == 1 and cfg.progress is False
    assert sorted(keys) == sorted(paper_grid()) and len(subdirs) == 50


def test_a_command_line_value_narrows_the_sweep():
    jobs = sweep_jobs("paper", ["map=7x7", "+sweep/swarm=baseline,3uav_global"])
    keys = sorted(job_config(job, "paper")[0] for job in jobs)
    assert keys == sorted(
        JobKey("7x7", n, mode, model)
        for n, mode in ((1, "local"), (3, "global"))
        for model in ("proposed", "puente2022")
    )


BUDGET_KEYS = ("frames", "envs_per_seed", "epsilon_fraction", "epsilon_end", "imitation")


def test_dqn_sweep_sizes_each_budget_by_one_rule():
    defaults = OmegaConf.load(CONF / "model" / "dqn.yaml")
    large = {"envs_per_seed": 48, "epsilon_fraction": 1.0, "epsilon_end": 0.3, "imitation": 0.25}
    jobs = sweep_jobs("dqn")
    assert len(jobs) == 25
    for job in jobs:
        cfg = compose_full([*job, "+sweep=dqn"])
        free = sum(row.count(".") for row in cfg.map.grid)
        case = f"{cfg.map.name}_{cfg.uavs}uav_{cfg.mode.name}"
        model = OmegaConf.to_container(cfg.model, resolve=True)
        assert model["name"] == "dqn" and list(cfg.seeds) == [0, 1, 2, 3, 4]
        got = {key: model[key] for key in BUDGET_KEYS}
        if cfg.map.name in ("8x8", "9x9"):  # 48 and 60 free cells: above the rule's 45
            assert got == {**large, "frames": 125 * free} and got["frames"] in (6000, 7500), case
        else:  # 21-39 free cells: the model's own defaults
            assert got == {key: defaults[key] for key in BUDGET_KEYS}, case
    # a value on the command line still wins
    cfg = compose_full(["+sweep=dqn", "map=9x9", "+sweep/swarm=3uav_global", "model.frames=50"])
    assert OmegaConf.to_container(cfg.model, resolve=True)["frames"] == 50


def test_sized_budget():
    large = {"envs_per_seed": 48, "imitation": 0.25}
    rule = {"above": 45, "frames_per_free_cell": 125, "large": large}
    assert sized_budget(45, rule) == {}
    assert sized_budget(46, rule) == {**large, "frames": 5750}
    for bad, message in (
        ({**rule, "above": "foo"}, "budget_rule.above must be an integer"),
        ({**rule, "frames_per_free_cell": 0}, "budget_rule.frames_per_free_cell must be at least 1"),
        ({**rule, "large": {"lr": 0.1}}, "budget_rule.large may set only"),
        ({"above": 45, "large": large}, "budget_rule must have the keys"),
        (None, "budget_rule must have the keys"),
    ):
        with pytest.raises(UavswarmError, match=message):
            sized_budget(60, bad)
    # the sweep interpolates exactly the keys the rule may set, and frames
    interpolated = OmegaConf.load(CONF / "sweep" / "dqn.yaml").model
    assert set(interpolated) == {"frames", *RULE_KEYS}


@pytest.mark.skipif(not has("hydra_plugins.hydra_submitit_launcher"), reason="hydra-submitit-launcher not installed")
def test_slurm_launcher_config():
    launcher = compose_full(["+sweep=paper", "hydra/launcher=slurm", "hydra.launcher.partition=cpu"]).hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher")
    assert (launcher.cpus_per_task, launcher.nodes, launcher.tasks_per_node) == (1, 1, 1)
    assert launcher.partition == "cpu" and launcher.array_parallelism >= 50 and launcher.timeout_min >= 60


@pytest.mark.skipif(not has("hydra_plugins.hydra_ray_launcher"), reason="hydra-ray-launcher not installed")
def test_ray_launcher_config():
    launcher = compose_full(["+sweep=paper", "hydra/launcher=ray_cluster"]).hydra.launcher
    assert launcher._target_.endswith("RayLauncher")
    assert launcher.ray.remote.num_cpus == 1


def label(job_dir: Path) -> str:
    """A sweep job's directory name without its config id (``5x5_2uav_local_proposed_1a2b3c4d``)."""
    name, config_id = job_dir.name.rsplit("_", 1)
    assert re.fullmatch("[0-9a-f]{8}", config_id), job_dir.name
    return name


def train(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.train", "-m", *args],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def report(directory, *extra):
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.report", str(directory), *extra],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.slow  # tests/test_run_folders.py runs a joblib sweep and its rerun in the default suite
@pytest.mark.skipif(not has("hydra_plugins.hydra_joblib_launcher"), reason="hydra-joblib-launcher not installed")
def test_joblib_multirun_writes_results_and_a_rerun_skips_them(tmp_path):
    args = [
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "map=5x5",
        "uavs=1,2",
        "seeds=[0]",
        "episodes=1",
        "max_cycles=30",
        "progress=false",
        f"hydra.sweep.dir={tmp_path}",
    ]
    first = train(*args)
    assert first.returncode == 0, first.stderr[-2000:]
    files = sorted(tmp_path.glob("*/results.json"))
    assert [label(f.parent) for f in files] == ["5x5_1uav_local_proposed", "5x5_2uav_local_proposed"]
    before = [f.read_text() for f in files]
    proc = report(tmp_path, "--no-figures")  # figures: the slow test below and test_report.py
    assert proc.returncode == 0, proc.stderr
    table = (tmp_path / "table.csv").read_text().splitlines()
    assert len(table) == 3 and table[1].startswith("5x5,1,local,proposed,1,")
    assert "skipped" not in proc.stdout  # real training output passes every check of the readers
    # a copy of a real results.json cut short is skipped and listed, the rest still reported
    cut = tmp_path / "copy" / "results.json"
    cut.parent.mkdir()
    cut.write_text(files[0].read_text()[:500])
    proc = report(tmp_path, "--no-figures")
    assert proc.returncode == 0, proc.stderr
    assert "1 file(s) skipped" in proc.stdout and f"{cut}: not valid JSON (truncated or corrupt?)" in proc.stdout
    assert (tmp_path / "table.csv").read_text().splitlines() == table
    assert f"- {cut}: not valid JSON" in (tmp_path / "report.md").read_text()
    cut.unlink()
    again = train(*args)
    assert again.returncode == 0, again.stderr[-2000:]
    assert again.stdout.count("skipping") == 2
    assert [f.read_text() for f in files] == before


@pytest.mark.slow
@pytest.mark.skipif(not has("hydra_plugins.hydra_joblib_launcher"), reason="hydra-joblib-launcher not installed")
def test_quick_sweep_through_joblib(tmp_path):
    args = [
        "+sweep=paper_quick",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "map=5x5",
        "model=proposed",
        "+sweep/swarm=baseline,2uav_global",
        "episodes=1",
        "max_cycles=20",
        f"hydra.sweep.dir={tmp_path}",
    ]
    proc = train(*args)
    assert proc.returncode == 0, proc.stderr[-2000:]
    dirs = sorted(p.parent for p in tmp_path.glob("*/results.json"))
    assert [label(d) for d in dirs] == ["5x5_1uav_local_proposed", "5x5_2uav_global_proposed"]
    results = json.loads((dirs[1] / "results.json").read_text())
    assert results["config"]["seeds"] == [0, 1, 2] and results["config"]["mode"] == "global"
    proc = report(tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "figures" / "paths_5x5_2uav.png").exists() and (tmp_path / "report.md").exists()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.skipif(not (has("ray") and has("hydra_plugins.hydra_ray_launcher")), reason="ray launcher not installed")
def test_ray_cluster_on_loopback(tmp_path):
    """A head node on 127.0.0.1 only, the sweep sent to it through the shipped ray_cluster config."""
    ray = shutil.which("ray", path=str(Path(sys.executable).parent))
    port = free_port()
    # a short path: Ray's socket paths below it must stay under the 107 characters of AF_UNIX
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    # Ray >= 2.5x turns token authentication on by default: head and driver share a token file
    token = tmp_path / "auth_token"
    token.write_text(secrets.token_hex(32))
    env = {
        **ENV,
        "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
        "RAY_ADDRESS": f"127.0.0.1:{port}",
        "RAY_AUTH_TOKEN_PATH": str(token),
    }
    start = [
        ray,
        "start",
        "--head",
        "--node-ip-address=127.0.0.1",
        f"--port={port}",
        "--num-cpus=2",
        "--include-dashboard=false",
        "--disable-usage-stats",
        f"--temp-dir={temp}",
    ]
    started = subprocess.run(start, env=env, capture_output=True, text=True, timeout=120)
    assert started.returncode == 0, started.stderr[-3000:]
    try:
        out = tmp_path / "sweep"
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "uavswarm.train",
                "-m",
                "hydra/launcher=ray_cluster",
                "map=5x5",
                "uavs=1,2",
                "seeds=[0]",
                "episodes=1",
                "max_cycles=20",
                "progress=false",
                f"hydra.sweep.dir={out}",
            ],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=400,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert len(list(out.glob("*/results.json"))) == 2
    finally:
        subprocess.run([ray, "stop"], env=env, capture_output=True, timeout=120)
        shutil.rmtree(temp, ignore_errors=True)
