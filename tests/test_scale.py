"""The scale benchmark's rows: the figures of make_plan, the gaps to both bounds, its own process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uavswarm.planners import make_plan
from uavswarm.planners.bounds import Bounds
from uavswarm.planners.grid import Grid
from uavswarm.planners.scale import one_plan, scale_map

ROOT = Path(__file__).resolve().parent.parent


def test_a_row_holds_the_plan_and_both_gaps():
    row = one_plan(16, 3, "greedy", 10.0)
    layout = scale_map(16, 3)
    plan = make_plan(layout, "greedy")
    assert (row["total_actions"], row["cycles"], row["bound_total"]) == (plan.total_actions, plan.cycles, plan.bound)
    assert row["bound_makespan"] == Bounds(Grid(layout)).lower_bound("makespan")
    assert row["gap_total"] == pytest.approx(plan.total_actions / plan.bound - 1, abs=1e-4)
    assert row["gap_makespan"] == pytest.approx(plan.cycles / row["bound_makespan"] - 1, abs=1e-4)
    assert len(layout.starts) == 3 and len(set(layout.starts)) == 3  # one start per UAV


def test_the_child_process_prints_one_row():
    done = subprocess.run(
        [sys.executable, "-m", "uavswarm.planners.scale", json.dumps([16, 3, "boustrophedon", 10])],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    row = json.loads(done.stdout)
    assert row["planner"] == "boustrophedon" and row["error"] == "" and row["peak_mib"] > 0


def test_the_markdown_table_shows_each_row_and_a_refusal_in_one_cell():
    from uavswarm.planners.scale import markdown_table

    row = one_plan(16, 3, "stc", 10.0)
    refused = {"size": "64x64", "uavs": 16, "free_cells": 3686, "planner": "optimal", "error": "map is too large for"}
    lines = markdown_table([row, refused]).splitlines()
    assert len(lines) == 4 and lines[0].startswith("| map | UAVs |")
    gap = 100 * row["gap_total"]
    assert lines[2].startswith(
        f"| 16x16 | 3 | {row['free_cells']} | stc | {row['total_actions']} ({row['bound_total']}, {gap:.1f}%) |"
    )
    assert lines[3] == "| 64x64 | 16 | 3686 | optimal | refused: model too large for CP-SAT | | | |"


def test_the_policy_rows_are_its_plans_and_a_map_past_the_flight_limit_is_not_run(monkeypatch):
    from uavswarm.algorithms.generalist import flight
    from uavswarm.planners import scale

    row = one_plan(16, 3, "policy", 10.0)
    plan = make_plan(scale_map(16, 3), "policy")  # the greedy flight: the same plan whatever the clock
    assert (row["planner"], row["error"]) == ("policy", "")
    assert (row["total_actions"], row["cycles"], row["bound_total"]) == (plan.total_actions, plan.cycles, plan.bound)
    assert "policy+polish" in scale.PLANNERS and scale.POLICY_PLANNERS["policy+polish"]["polish"] > 0
    monkeypatch.setattr(flight, "MAX_FREE_CELLS", plan.map.free_cells - 1)
    skipped = one_plan(16, 3, "policy+polish", 10.0)
    assert skipped["error"].startswith("not run: past") and "total_actions" not in skipped


def test_a_classical_planners_process_does_not_load_torch():
    """Each row's peak memory is its planner's: the policy's imports stay out of the others' processes."""
    code = (
        "import json, sys; from uavswarm.planners.scale import one_plan; one_plan(16, 3, 'stc', 10.0); "
        "print(json.dumps(sorted(m for m in ('torch', 'torchrl') if m in sys.modules)))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60, check=True
    )
    assert json.loads(done.stdout) == []
