"""``python -m uavswarm.plan`` as a user runs it: outputs, sweeps, and one-line errors."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from uavswarm.planners import load_plans
from uavswarm.task.replay import replay

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}
HAS_ORTOOLS = importlib.util.find_spec("ortools") is not None
SCHEMA = {"map", "planner", "objective", "total_actions", "cycles", "sum_path_lengths", "invalid_actions", "covered",
          "optimal", "bound", "seconds", "actions", "gap"}  # fmt: skip


def plan(*args, cwd=ROOT):
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.plan", *args], cwd=cwd, env=ENV, capture_output=True, text=True, timeout=600
    )


def test_a_run_writes_plan_json_and_plan_png(tmp_path):
    out = tmp_path / "run"
    proc = plan("map=7x7", "uavs=2", "planner=greedy", f"hydra.run.dir={out}")
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "plan.json").read_text())
    assert set(data) == SCHEMA
    assert data["map"]["name"] == "7x7" and data["map"]["starts"] == [[0, 0], [0, 0]]
    assert data["planner"] == "greedy" and data["objective"] == "total_actions" and data["covered"]
    assert (out / "plan.png").stat().st_size > 0
    assert f"total actions: {data['total_actions']}" in proc.stdout
    (path, loaded), *_ = load_plans(out).items()
    assert path == out / "plan.json"
    assert replay(loaded.map, loaded.actions).total_actions == data["total_actions"]


@pytest.mark.skipif(not HAS_ORTOOLS, reason="OR-Tools not installed (pip install 'uavswarm[exact]')")
def test_a_sweep_over_planners_puts_the_proven_optimum_first(tmp_path):
    sweep = tmp_path / "sweep"
    proc = plan("-m", "planner=optimal,greedy,partition,boustrophedon", "map=6x6", "uavs=3", f"hydra.sweep.dir={sweep}")
    assert proc.returncode == 0, proc.stderr
    plans = {p.planner: p for p in load_plans(sweep).values()}
    assert sorted(plans) == ["boustrophedon", "greedy", "optimal", "partition"]
    best = plans["optimal"]
    assert best.optimal and best.bound == best.total_actions
    assert all(best.total_actions <= p.total_actions for p in plans.values())


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["uavs=0"], "uavs must be a positive integer"),
        (["planner=astar"], "unknown planner 'astar'"),
        (["planner=greedy", "objective=energy"], "unknown objective 'energy'"),
        (["planner=partition", "planner.iterations=-3"], "iterations must be a positive integer"),
        (["map=10x10"], "unknown map '10x10'"),
        (["map=file", "map.path=/no/such/map.txt"], "map file not found"),
    ],
)
def test_bad_input_gives_one_line_and_a_nonzero_exit(tmp_path, args, message):
    out = tmp_path / "bad"
    proc = plan(*args, f"hydra.run.dir={out}")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (out / "plan.json").exists()


def test_impossible_coverage_fails_without_touching_earlier_outputs(tmp_path):
    field = tmp_path / "field.txt"
    field.write_text("..#\n###\n#..\n")  # the bottom-right cells cannot be reached from (0,0)
    out = tmp_path / "earlier"
    out.mkdir()
    (out / "plan.json").write_text("{}")
    (out / "plan.png").write_bytes(b"png")
    proc = plan("map=file", f"map.path={field}", "planner=greedy", f"hydra.run.dir={out}")
    assert proc.returncode == 2 and "cannot be reached" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert (out / "plan.json").read_text() == "{}" and (out / "plan.png").read_bytes() == b"png"
