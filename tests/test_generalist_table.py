"""The generalist table: its rows, ratios and target lines from given figures, and the command's
refusals (no baselines file, a bad search time)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uavswarm.errors import UavswarmError
from uavswarm.planners.generalist_table import case_rows, summary_lines
from uavswarm.task.suite import case

ROOT = Path(__file__).resolve().parent.parent


def figures(total: int, cycles: int, **extra) -> dict:
    return {"total_actions": total, "cycles": cycles, "seconds": 0.5, **extra}


def baseline(total: int, cycles: int, bound: int, proven: bool) -> dict:
    return figures(total, cycles, height=5, width=5, free_cells=21, bound=bound, optimal=proven)


def test_rows_take_the_proven_optimum_or_the_bound_as_reference():
    item = case("paper-5x5-2uav")
    baselines = {
        (item.name, "optimal"): baseline(22, 11, 22, True),
        (item.name, "greedy"): baseline(24, 12, 20, False),
        (item.name, "partition"): baseline(30, 15, 20, False),
        (item.name, "boustrophedon"): baseline(37, 19, 20, False),
        (item.name, "stc"): baseline(26, 13, 20, False),
        (item.name, "darp"): baseline(23, 12, 20, False),
        (item.name, "improve"): baseline(22, 11, 22, True),
    }
    policy = [
        {"case": item.name, "planner": "policy", **figures(26, 13, fallback_moves=2, flights=1)},
        {"case": item.name, "planner": "policy+search", **figures(25, 13, fallback_moves=0, flights=33)},
        {"case": item.name, "planner": "policy+polish", **figures(24, 12, fallback_moves=0, flights=20)},
    ]
    (row,) = case_rows([item], baselines, policy)
    assert row["reference"] == 22 and row["proven"] and row["best_known"] == 22
    assert row["policy_ratio"] == pytest.approx(26 / 22) and row["policy+search_cycles"] == 13
    assert row["policy+polish_ratio"] == pytest.approx(24 / 22) and row["improve_total"] == 22
    assert row["fallback_moves"] == 2 and row["flights"] == 33
    # the best classical planner of the case: darp's 23, below the three heuristics' best (greedy, 24)
    assert row["classical_best"] == "darp" and row["classical_total"] == 23
    assert row["classical_ratio"] == pytest.approx(23 / 22)
    lines = summary_lines([row])
    assert lines[-1] == (
        "  - at most 1.10 times the optimum: greedy policy 0, with search 0, with search and polish 1 of 1 "
        f"(mean ratio {24 / 22:.3f})"
    )
    # proven by improve's exact stage alone: its optimum is the reference
    baselines[(item.name, "optimal")] = baseline(24, 12, 20, False)
    (row,) = case_rows([item], baselines, policy)
    assert row["proven"] and row["reference"] == 22
    # unproven: the ratio is to the highest of the rows' bounds
    baselines[(item.name, "improve")] = baseline(22, 11, 20, False)
    (row,) = case_rows([item], baselines, policy)
    assert not row["proven"] and row["reference"] == 20 and row["policy_ratio"] == pytest.approx(26 / 20)
    baselines[(item.name, "stc")] = baseline(26, 13, 21, False)
    assert case_rows([item], baselines, policy)[0]["reference"] == 21
    baselines[(item.name, "stc")] = baseline(26, 13, 20, False)
    lines = summary_lines([row])
    assert lines[0] == "- zero-shot greedy flights with 0 fallback moves: 0 of 1 cases"
    assert "paper cases (1): mean ratio to the optimum, greedy policy 1.300" in lines[-2]
    assert lines[-2].endswith(f"the best classical planner of each case {23 / 20:.3f}")


def test_large_map_lines_compare_every_planner_with_the_best_heuristic_and_optimal():
    item = case("test-large-00")
    baselines = {
        (item.name, p): {**baseline(total, 30, 100, False), "height": 12, "width": 12}
        for p, total in (("optimal", 200), ("greedy", 250), ("partition", 200), ("boustrophedon", 300),
                         ("stc", 180), ("darp", 260), ("improve", 150))
    }  # fmt: skip
    policy = [
        {"case": item.name, "planner": p, **figures(total, 30, fallback_moves=0, flights=1)}
        for p, total in (("policy", 190), ("policy+search", 180), ("policy+polish", 210))
    ]
    lines = summary_lines(case_rows([item], baselines, policy))
    large = next(i for i, line in enumerate(lines) if line.startswith("- test maps 12x12"))
    assert lines[large].endswith(
        "below the best heuristic by 5.0% (greedy policy) and 10.0% (with search) on average (target 10%); "
        "with search no worse than optimal after 60 s on 1 of 1"
    )
    assert lines[large + 1] == (
        "  - with search and polish -5.0% below, no worse than optimal on 0 of 1; improve after 60 s 25.0% below, "
        "on 1 of 1; mean ratio to the reference: with search 1.800, with search and polish 2.100, improve 1.500"
    )
    # against the best of all five classical planners (stc's 180): the search only ties it
    assert lines[large + 2] == (
        "  - below the best classical planner of each map (of greedy, partition, boustrophedon, stc, darp): "
        "greedy policy -5.6% on average, fewer actions on 0 of 1; with search 0.0%, on 0; with search and polish "
        "-16.7%, on 0"
    )


def test_missing_figures_are_named():
    from uavswarm.errors import UavswarmError

    item = case("paper-5x5-1uav")
    with pytest.raises(UavswarmError, match="no figures for optimal"):
        case_rows([item], {}, [])


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.planners.generalist_table", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_bad_input_is_one_line(tmp_path):
    done = run("--baselines", str(tmp_path / "none.csv"), "--out-dir", str(tmp_path))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "no baselines file" in done.stderr
    done = run("--split", "nope", "--out-dir", str(tmp_path))
    assert done.returncode == 2 and "unknown split" in done.stderr
    assert not list(tmp_path.iterdir())  # nothing written


def test_rows_of_another_search_seed_are_refused_and_kept(tmp_path):
    """A policy.csv resumed with another --seed would mix two searches: one line, exit 2, the file
    as it was."""
    from uavswarm.planners.generalist_table import POLICY_COLUMNS, read_policy_rows

    rows = tmp_path / "policy.csv"
    row = "paper-5x5-1uav,paper,5,5,21,1,policy,23,23,22,0,1,0.01,0"
    rows.write_text(",".join(POLICY_COLUMNS) + "\n" + row + "\n")
    before = rows.read_bytes()
    done = run("--split", "paper", "--seed", "1", "--out-dir", str(tmp_path))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "rows of --seed 0, not 1: give another --out-dir" in done.stderr
    assert rows.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["policy.csv"]
    # a table written before --seed existed: its rows are seed 0's
    rows.write_text(",".join(POLICY_COLUMNS[:-1]) + "\n" + row.rsplit(",", 1)[0] + "\n")
    assert read_policy_rows(rows) == [dict(zip(POLICY_COLUMNS, row.split(","), strict=True))]


def test_the_tuned_table_reads_each_run_beside_the_zero_shot_figures(tmp_path):
    from uavswarm.planners.generalist_tuned import markdown, tuned_rows

    table = tmp_path / "table.csv"
    table.write_text(
        "case,split,reference,proven,policy_total,policy+search_total\n"
        "paper-5x5-1uav,paper,23,True,23,23\npaper-8x8-3uav,paper,64,True,78,76\ntest-small-00,test,31,True,35,31\n"
    )
    runs = tmp_path / "runs"

    def rounds(*greedy_and_seconds):
        return [{"tuned_greedy_total_actions": g, "seconds": t} for g, t in greedy_and_seconds]

    for name, best, greedy, seconds in (("paper-5x5-1uav", 23, 23, 20.0), ("paper-8x8-3uav", 71, 72, 200.0)):
        (runs / name).mkdir(parents=True)
        summary = {"tune_map": name, "best_total_actions": best, "tuned_greedy_total_actions": greedy,
                   "steps": 2, "seconds": seconds, "history": rounds((greedy + 1, 5.0), (greedy, seconds))}  # fmt: skip
        (runs / name / "training.json").write_text(json.dumps(summary))
    local = runs / "paper-8x8-3uav-local"
    local.mkdir()
    # the kept weights (66) written after round 1, at 100 s; the run went on to 400 s
    history = rounds((66, 100.0), (66, 250.0), (66, 400.0))
    figures = {"best_total_actions": 66, "tuned_greedy_total_actions": 66, "seconds": 400.0, "steps": 3}
    local_run = {**summary, **figures, "history": history, "config": {"tune_mode": "local"}}
    (local / "training.json").write_text(json.dumps(local_run))
    rows = tuned_rows(runs, table)
    assert [(r["case"], r["mode"]) for r in rows] == [
        ("paper-5x5-1uav", "any"), ("paper-8x8-3uav", "global"), ("paper-8x8-3uav", "local")
    ]  # fmt: skip
    assert rows[1]["ratio"] == pytest.approx(72 / 64) and rows[1]["zero_shot_search"] == 76  # the greedy flight's
    assert rows[1]["kept_seconds"] == 200.0 and rows[0]["kept_seconds"] == 20.0
    assert rows[2]["ratio"] == pytest.approx(66 / 64) and rows[2]["tuned_best"] == 66 and rows[2]["kept_seconds"] == 100
    text = markdown(rows)
    assert "written within 300 s: 2 of 3 runs" in text and f"mean ratio {(1 + 72 / 64 + 66 / 64) / 3:.3f}" in text
    assert "kept weights written after 200 s at most; longest run 400 s." in text
    assert "| paper-8x8-3uav | local | 64 | 78 | 76 | 66 | 66 | 1.031 | 3 | 100 | 400 |" in text
    (local / "training.json").write_text(json.dumps({**summary, "config": {"tune_mode": "global"}}))
    with pytest.raises(UavswarmError, match="not a tune_mode=local run"):
        tuned_rows(runs, table)
    (local / "training.json").unlink()
    (runs / "paper-5x5-1uav" / "training.json").write_text(json.dumps({**summary, "tune_map": "paper-6x6-1uav"}))
    with pytest.raises(UavswarmError, match="not a search fine-tuning run of paper-5x5-1uav"):
        tuned_rows(runs, table)
    (runs / "paper-5x5-1uav" / "training.json").write_text("{not json")
    with pytest.raises(UavswarmError, match="unreadable figures for paper-5x5-1uav"):
        tuned_rows(runs, table)
    with pytest.raises(UavswarmError, match="no finished fine-tuning run"):
        tuned_rows(tmp_path / "none", table)
    done = subprocess.run(
        [sys.executable, "-m", "uavswarm.planners.generalist_tuned", "--table", str(tmp_path / "no.csv")],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 2 and done.stderr.strip().endswith("no generalist table (run make generalist-table)")


def test_rows_flown_with_other_settings_are_refused_and_kept(tmp_path):
    """policy.json beside policy.csv records the checkpoint (its hash), the search's time and
    rollouts and the polish: rows flown with other ones, rows without it, and rows that are not
    figures are one line, exit 2, the files as they were."""
    import torch

    from uavswarm.planners.generalist_table import POLICY_COLUMNS, SETTINGS_FILE, policy_settings
    from uavswarm.planners.policy import SHIPPED_CHECKPOINT

    rows, settings = tmp_path / "policy.csv", tmp_path / SETTINGS_FILE
    row = "paper-5x5-1uav,paper,5,5,21,1,policy,23,23,22,0,1,0.01,0"
    rows.write_text(",".join(POLICY_COLUMNS) + "\n" + row + "\n")
    settings.write_text(json.dumps(policy_settings(str(SHIPPED_CHECKPOINT), 10.0, 100_000)))
    other = tmp_path / "other.pt"
    torch.save({**torch.load(SHIPPED_CHECKPOINT, weights_only=True), "note": "retrained"}, other)
    before = rows.read_bytes(), settings.read_bytes()

    def refused(*args: str) -> str:
        done = run("--split", "paper", "--out-dir", str(tmp_path), *args)
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert (rows.read_bytes(), settings.read_bytes()) == before
        return done.stderr

    assert "flown with other settings (differs in search_seconds" in refused("--search-seconds", "5")
    assert "(differs in checkpoint_sha256" in refused("--checkpoint", str(other))
    assert "(differs in rollouts" in refused("--rollouts", "3")
    rows.write_text(",".join(POLICY_COLUMNS) + "\n" + row.replace(",23,23,", ",-5,23,") + "\n")
    before = rows.read_bytes(), settings.read_bytes()
    assert "line 2 is not a row of policy results (a negative figure)" in refused()
    rows.write_text(",".join(POLICY_COLUMNS) + "\n" + row[:30] + "\n")
    before = rows.read_bytes(), settings.read_bytes()
    assert "line 2 is not a row of policy results (not as many fields as columns)" in refused()
    settings.unlink()
    rows.write_text(",".join(POLICY_COLUMNS) + "\n" + row + "\n")
    done = run("--split", "paper", "--out-dir", str(tmp_path))
    assert done.returncode == 2 and f"rows without {SETTINGS_FILE} beside them" in done.stderr
    # settings no table can be flown with: refused before anything is written
    for args in (["--rollouts", "-1"], ["--seed", "-1"], ["--search-seconds", "inf"]):
        done = run("--split", "paper", "--out-dir", str(tmp_path / "new"), *args)
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "new").exists()
    done = run("--split", "paper", "--out-dir", str(rows))
    assert done.returncode == 2 and done.stderr.strip().endswith("a file, not a folder")
