"""``python -m uavswarm.compare``: the DQN against the optimum and the paper's system, on synthetic sweeps."""

import csv
import json
import os
import subprocess
import sys

import pytest
from test_report import ROOT, write_plan, write_run

from uavswarm.analysis.compare import compare, comparison_markdown, comparison_records

ENV = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}


@pytest.fixture
def sweeps(tmp_path):
    dqn, paper = tmp_path / "dqn", tmp_path / "paper"
    write_run(dqn / "5x5_2uav_global_dqn", ("5x5", 2, "global", "dqn"), [30] * 5, [24, 26, 22, 28, 25])
    write_run(dqn / "5x5_2uav_local_dqn", ("5x5", 2, "local", "dqn"), [30] * 5, [24, None, 22, 28, 25])
    write_run(dqn / "5x5_1uav_local_dqn", ("5x5", 1, "local", "dqn"), [30] * 5, [30, 30, 30, 30, 30])
    (dqn / "5x5_2uav_global_dqn" / "timing.json").write_text(json.dumps({"train_seconds": 61.5, "seeds": 5}))
    write_plan(dqn / "planners" / "a" / "plan.json", "5x5", 2, "optimal", 22, optimal=True)
    write_plan(dqn / "planners" / "b" / "plan.json", "5x5", 1, "optimal", 23, optimal=True)
    write_run(paper / "5x5_2uav_global_proposed", ("5x5", 2, "global", "proposed"), [40, 44, 42], [None, 50, None])
    write_run(paper / "5x5_2uav_global_puente2022", ("5x5", 2, "global", "puente2022"), [90, 90, 90])
    return dqn, paper


def test_records_hold_the_measured_figures(sweeps):
    dqn, paper = sweeps
    records = {(r["map"], r["uavs"], r["mode"]): r for r in comparison_records(dqn, paper)}
    g = records[("5x5", 2, "global")]
    assert g["optimum"] == 22 and g["dqn_covered"] == 5 and g["seeds"] == 5
    assert g["dqn_greedy_mean"] == pytest.approx(25.0) and g["ratio"] == pytest.approx(25 / 22)
    assert g["within_1_25"] and g["train_seconds"] == pytest.approx(61.5)
    assert g["paper_best"] == pytest.approx(42.0) and g["paper_greedy"] == 50 and g["paper_greedy_covered"] == "1/3"
    # the paper's published Table (docs/paper_table.csv) for the proposed system, whatever the sweep
    assert (g["published_mean"], g["published_std"]) == (86.6, 34.62)
    label = "reproduction (paper: 3 seeds, 4 episodes, 40 cycles — a smoke test, not the paper's protocol)"
    assert g["paper_protocol"] == label
    local = records[("5x5", 2, "local")]
    assert local["dqn_covered"] == 4 and local["ratio"] is None and not local["within_1_25"]  # a seed missed
    assert local["paper_best"] is None and local["train_seconds"] is None and local["paper_protocol"] is None
    assert local["published_mean"] == 79.4
    one = records[("5x5", 1, "any")]
    assert one["ratio"] == pytest.approx(30 / 23) and not one["within_1_25"]
    assert one["published_mean"] == 189.0  # one UAV: the paper's baseline
    text = comparison_markdown(list(records.values()), label=label)
    assert "| 5x5 | 2 | global | 22 | 86.6 ± 34.6 | 42.0 | 50.0 (1/3) | 25.0 ± 2.2 | 5/5 | 1.14 | yes | 62 |" in text
    assert f"| paper's Table (published) | {label}: best | {label}: greedy |" in text
    assert "| paper best" not in text
    assert "1 of 3 configurations" in text


def test_without_a_paper_sweep_the_published_column_remains(sweeps, tmp_path):
    dqn, _ = sweeps
    result = compare(dqn)
    assert result.label is None and all(r["paper_protocol"] is None for r in result.records)
    text = comparison_markdown(result.records, result.notes, result.label)
    assert "| paper's Table (published) | reproduction: best | reproduction: greedy |" in text
    bad = tmp_path / "bad.csv"
    bad.write_text("map,uavs\n")
    done = subprocess.run([sys.executable, "-m", "uavswarm.compare", str(dqn), "--paper-table", str(bad)],
                          cwd=ROOT, env=ENV, capture_output=True, text=True)  # fmt: skip
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1 and str(bad) in done.stderr


def test_command_writes_csv_and_markdown(sweeps):
    dqn, paper = sweeps
    done = subprocess.run([sys.executable, "-m", "uavswarm.compare", str(dqn), "--paper", str(paper)],
                          cwd=ROOT, env=ENV, capture_output=True, text=True)  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = list(csv.DictReader((dqn / "comparison.csv").open()))
    assert len(rows) == 3 and (dqn / "comparison.md").read_text() == done.stdout
    assert (
        "reproduction (paper: 3 seeds, 4 episodes, 40 cycles — a smoke test, not the paper's protocol): best"
        in done.stdout
    )


def test_bad_directories_give_one_line(tmp_path):
    for args in ([str(tmp_path / "missing")], [str(tmp_path)]):
        done = subprocess.run([sys.executable, "-m", "uavswarm.compare", *args], cwd=ROOT, env=ENV,
                              capture_output=True, text=True)  # fmt: skip
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
