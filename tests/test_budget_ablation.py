"""The budget experiment and the ablation beside the paper's Table, on synthetic sweeps."""

import csv
import json
import statistics
import subprocess
import sys
from pathlib import Path

import pytest
from test_report import ENV, ROOT, lockstep

from uavswarm.algorithms.paper.config import FIDELITY_CHOICES
from uavswarm.analysis import ablation, budget
from uavswarm.analysis.paper import read_paper_table
from uavswarm.analysis.stats import welch_from_stats
from uavswarm.analysis.sweep import JobKey
from uavswarm.errors import UavswarmError
from uavswarm.results import make_results
from uavswarm.task.maps import load_map

AUTHORS = {k: v[0] for k, v in FIDELITY_CHOICES.items()}
TEXTBOOK = {k: v[1] for k, v in FIDELITY_CHOICES.items()}
PAPER = read_paper_table()


def write_run(job_dir: Path, key: JobKey, seeds: list[list[int | None]], max_cycles=100, fidelity=None, greedy=None):
    """A results.json whose seed i flew the episodes ``seeds[i]``: a number is a covering episode's
    total actions, None an episode cut at the budget."""
    layout = load_map(key.map, n_uavs=key.uavs)
    runs = []
    for seed, totals in enumerate(seeds):
        episodes = []
        for e, total in enumerate(totals):
            covered = total is not None
            flown = total if covered else max_cycles * key.uavs
            episodes.append({"episode": e, "total_actions": flown, "cycles": -(-flown // key.uavs), "covered": covered,
                             "coverage": 1.0 if covered else 0.5, "invalid_actions": 0, "return": -1.0,
                             "epsilon": 0.4, "loss": 0.1})  # fmt: skip
        done = [(t, e) for e, t in enumerate(totals) if t is not None]
        best = min(done) if done else None
        g = (greedy or {}).get(seed)
        g_total = g if g is not None else max_cycles * key.uavs
        runs.append({
            "seed": seed,
            "episodes": episodes,
            "best": None if best is None else {"episode": best[1], "total_actions": best[0],
                                               "actions": lockstep(best[0], key.uavs)},
            "eval": {"total_actions": g_total, "covered": g is not None, "coverage": 1.0 if g else 0.3,
                     "actions": lockstep(g_total, key.uavs)},
        })  # fmt: skip
    config = {"map": key.map, "uavs": key.uavs, "mode": key.mode, "model": {"name": key.model},
              "fidelity": dict(AUTHORS if fidelity is None else fidelity), "seeds": list(range(len(seeds))),
              "episodes": len(seeds[0]), "max_cycles": max_cycles, "device": "cpu", "threads": 1}  # fmt: skip
    job_dir.mkdir(parents=True)
    (job_dir / ".hydra").mkdir()
    (job_dir / "results.json").write_text(json.dumps(make_results(config, layout.to_dict(), runs)))


def read_csv(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


KEY = JobKey("5x5", 2, "local", "proposed")
SEEDS = [[None, 90, 60, 75], [120, None, None, 80], [None, None, None, None]]


# ---------------------------------------------------------------- readings
@pytest.mark.parametrize(
    "reading, expected",
    [("best", [60, 80]), ("median", [75, 100]), ("mean", [75, 100]), ("first", [90, 120]), ("last", [75, 80]),
     ("cycles", [30, 40])],
)  # fmt: skip
def test_each_reading_turns_the_covering_episodes_into_one_figure(reading, expected):
    values = [budget.seed_value([{"total_actions": t or 999, "cycles": (t or 999) // 2, "covered": t is not None}
                                 for t in s], reading) for s in SEEDS]  # fmt: skip
    assert values == [*expected, None]  # a seed that never covered has no figure under any reading


def test_the_best_reading_is_the_reports_best_total(tmp_path):
    write_run(tmp_path / "a", KEY, SEEDS)
    records = budget.budget_records(budget.rows_by_budget(budget.scan(tmp_path).runs), PAPER)
    best = next(r for r in records if r["reading"] == "best")
    assert (best["mean"], best["n"], best["n_seeds"]) == (70, 2, 3)


# ---------------------------------------------------------------- the budget report
def test_budgets_are_kept_apart_and_compared_with_the_paper(tmp_path):
    exp, other = tmp_path / "budget", tmp_path / "paper"
    write_run(exp / "a", KEY, [[70, 90], [80, None]], max_cycles=100)
    write_run(exp / "b", KEY, [[60, 50], [40, None]], max_cycles=200)
    write_run(other / "c", KEY, [[30, 20], [None, 25]], max_cycles=1000)
    # a configuration only the other sweep holds lends nothing
    write_run(other / "d", JobKey("6x6", 1, "local", "proposed"), [[100, 120]], max_cycles=1000)
    report = budget.write_budget_report(exp, [other])
    assert report.budgets == [100, 200, 1000] and report.cells == 1
    rows = read_csv(exp / "budget.csv")
    best = {int(r["max_cycles"]): r for r in rows if r["reading"] == "best"}
    paper = PAPER[KEY]
    assert [float(best[b]["mean"]) for b in (100, 200, 1000)] == [75, 45, 22.5]
    expected = welch_from_stats(75, statistics.stdev([70, 80]), 2, paper.mean, paper.std, 5)
    assert float(best[100]["welch_p"]) == pytest.approx(expected.p_value)
    assert float(best[100]["ratio"]) == pytest.approx(75 / paper.mean)
    assert best[100]["within_20"] == str(abs(75 / paper.mean - 1) <= 0.2)
    # a cell only one budget holds is listed but left out of the agreement, which compares the
    # budgets on the same cells
    write_run(exp / "e", JobKey("5x5", 3, "local", "proposed"), [[60, 50]], max_cycles=100)
    budget.write_budget_report(exp, [other])
    assert len(read_csv(exp / "budget.csv")) == 4 * len(budget.READINGS)
    agree = read_csv(exp / "budget_agreement.csv")
    assert len(agree) == 3 * len(budget.READINGS)
    assert {a["cells"] for a in agree} == {"1"}
    text = (exp / "budget.md").read_text()
    assert "| 5x5 | 2 | local | proposed | 79.4 ± 7.8 | 75.0 ± 7.1 (2/2) ×0.94 |" in text


def test_a_budget_report_without_a_cell_of_the_paper_is_an_error_and_writes_nothing(tmp_path):
    write_run(tmp_path / "a", JobKey("5x5", 4, "local", "proposed"), [[70]])
    with pytest.raises(UavswarmError, match="no finished run of a cell of the paper's Table"):
        budget.write_budget_report(tmp_path)
    assert not list(tmp_path.glob("budget*"))
    with pytest.raises(UavswarmError, match="directory not found"):
        budget.write_budget_report(tmp_path / "missing")


# ---------------------------------------------------------------- the ablation
def test_a_run_is_named_by_the_switches_it_changed():
    assert ablation.fidelity_label(AUTHORS, AUTHORS, TEXTBOOK) == "authors"
    assert ablation.fidelity_label({}, AUTHORS, TEXTBOOK) == "authors"
    assert ablation.fidelity_label(TEXTBOOK, AUTHORS, TEXTBOOK) == "textbook (all nine)"
    one = {**AUTHORS, "next_state": "after_cycle"}
    assert ablation.fidelity_label(one, AUTHORS, TEXTBOOK) == "next_state=after_cycle"
    two = {**one, "output": "linear"}
    assert ablation.fidelity_label(two, AUTHORS, TEXTBOOK) == "output=linear, next_state=after_cycle"


def test_each_variant_is_set_beside_the_authors_code_and_the_paper(tmp_path):
    exp, other = tmp_path / "ablation", tmp_path / "paper"
    key = JobKey("5x5", 2, "global", "proposed")
    write_run(exp / "a", key, [[50, 40], [60, 70]], max_cycles=1000, fidelity={**AUTHORS, "output": "linear"},
              greedy={0: 30})  # fmt: skip
    write_run(exp / "b", key, [[None, None], [90, None]], max_cycles=1000, fidelity=TEXTBOOK)
    write_run(other / "c", key, [[80, 100], [120, None]], max_cycles=1000)  # the authors' code
    write_run(other / "d", key, [[10, 10], [10, 10]], max_cycles=100)  # another budget: not comparable
    report = ablation.write_ablation_report(exp, AUTHORS, TEXTBOOK, [other])
    assert (report.configurations, report.variants) == (1, 2)
    rows = read_csv(exp / "ablation.csv")
    assert [r["variant"] for r in rows] == ["authors", "output=linear", "textbook (all nine)"]
    authors, linear, textbook = rows
    assert float(authors["mean"]) == 100 and authors["ratio_authors"] == ""
    assert float(linear["mean"]) == 50 and float(linear["ratio_authors"]) == pytest.approx(0.5)
    p = welch_from_stats(50, statistics.stdev([40, 60]), 2, 100, statistics.stdev([80, 120]), 2).p_value
    assert float(linear["welch_p_authors"]) == pytest.approx(p)
    assert (linear["covered_episodes"], linear["episodes"], linear["greedy_covered"]) == ("4", "4", "1")
    assert (textbook["mean"], textbook["n"], textbook["covered_episodes"]) == ("90.0", "1", "1")
    assert float(textbook["ratio_paper"]) == pytest.approx(90 / PAPER[key].mean)
    assert "| output=linear | 50.0 ± 14.1 (2/2) | 0.50 (" in (exp / "ablation.md").read_text()


def test_an_ablation_without_the_authors_code_is_an_error_and_writes_nothing(tmp_path):
    write_run(tmp_path / "a", KEY, [[50]], fidelity=TEXTBOOK)
    with pytest.raises(UavswarmError, match="has both the authors' code and a variant"):
        ablation.write_ablation_report(tmp_path, AUTHORS, TEXTBOOK)
    assert not list(tmp_path.glob("ablation*"))


# ---------------------------------------------------------------- the entry points
def cli(module: str, *args):
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], cwd=ROOT, env=ENV, capture_output=True,
                          text=True, timeout=120)  # fmt: skip


def test_the_commands_write_their_reports(tmp_path):
    exp, other = tmp_path / "exp", tmp_path / "paper"
    key = JobKey("5x5", 2, "global", "proposed")
    write_run(exp / "a", key, [[50, 40]], max_cycles=1000, fidelity={**AUTHORS, "next_state": "after_cycle"})
    write_run(other / "b", key, [[80, 100]], max_cycles=1000)
    done = cli("uavswarm.ablation", exp, other)
    assert done.returncode == 0, done.stderr
    assert "1 configuration(s), 1 variant(s) beside the authors' code" in done.stdout
    assert (exp / "ablation.md").is_file()
    short = tmp_path / "budget"
    write_run(short / "c", key, [[90, None]], max_cycles=100)
    done = cli("uavswarm.budget", short, other)
    assert done.returncode == 0, done.stderr
    assert "1 cell(s) at max_cycles 100, 1000" in done.stdout and (short / "budget.md").is_file()


@pytest.mark.parametrize("module", ["uavswarm.budget", "uavswarm.ablation"])
@pytest.mark.parametrize("case", ["missing", "empty", "other_missing"])
def test_bad_input_is_one_line_and_exit_2(tmp_path, module, case):
    target = tmp_path / "sweep"
    args = [target]
    if case != "missing":
        target.mkdir()
    if case == "other_missing":
        write_run(target / "a", KEY, [[50]])
        args.append(tmp_path / "nowhere")
    done = cli(module, *args)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith("error: ") and done.stderr.count("\n") == 1
    assert not list(target.glob("budget*")) + list(target.glob("ablation*")) if target.exists() else True


def test_a_budget_that_fails_on_a_cell_does_not_look_better_for_it():
    records = []
    for b, means in ((100, ["", 50, 60, 70]), (1000, [500, 50, 60, 70])):
        for k, mean in enumerate(means):
            paper = 50.0 + 10 * k
            ratio = "" if mean == "" else mean / paper
            within = "" if mean == "" else abs(ratio - 1) <= 0.2
            records.append({"max_cycles": b, "reading": "best", "map": "5x5", "uavs": 1 + k, "mode": "local",
                            "model": "proposed", "paper_mean": paper, "mean": mean, "ratio": ratio,
                            "within_20": within, "significant": False})  # fmt: skip
    agree = {a["max_cycles"]: a for a in budget.agreement_records(records)}
    # the cell 100 cycles never covered is left out at 1000 cycles too: the same three cells
    assert [(a["cells"], a["with_data"], a["within_20"]) for a in agree.values()] == [(4, 3, 3), (4, 3, 3)]
    assert agree[100]["spearman_p"] == "" and agree[100]["spearman_rho"] == pytest.approx(1.0)  # 3 pairs: no p


def test_an_ablation_refuses_variants_trained_otherwise_than_the_authors_runs(tmp_path):
    key = JobKey("5x5", 2, "global", "proposed")
    write_run(tmp_path / "a", key, [[50, 40]], max_cycles=1000, fidelity=TEXTBOOK)
    write_run(tmp_path / "b", key, [[80, 100, 90]], max_cycles=1000)  # three episodes, not two
    with pytest.raises(UavswarmError, match=r"differ in more than the fidelity switches \(episodes 3 vs 2\)"):
        ablation.write_ablation_report(tmp_path, AUTHORS, TEXTBOOK)
    assert not list(tmp_path.glob("ablation*"))


# ---------------------------------------------------------------- the generalist beside the paper
def test_the_generalist_table_sits_beside_the_papers_and_the_reproduction(tmp_path):
    from uavswarm.analysis.generalist_paper import generalist_beside_paper

    table = tmp_path / "table.csv"
    columns = ["case", "split", "uavs", "reference", "proven", "policy_total", "policy+search_total", "optimal_total"]
    with table.open("w", newline="") as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        writer.writerow({"case": "paper-5x5-2uav", "split": "paper", "uavs": 2, "reference": 22, "proven": "True",
                         "policy_total": 25, "policy+search_total": 22, "optimal_total": 22})  # fmt: skip
        writer.writerow({"case": "test-small-00", "split": "test", "uavs": 2, "reference": 31, "proven": "True",
                         "policy_total": 36, "policy+search_total": 31, "optimal_total": 31})  # fmt: skip
    sweep = tmp_path / "paper"
    write_run(sweep / "a", JobKey("5x5", 2, "global", "proposed"), [[50, 40], [60, None]], max_cycles=1000)
    text = generalist_beside_paper(table, sweep)
    assert (tmp_path / "paper.md").read_text() == text
    row = next(line for line in text.splitlines() if line.startswith("| paper-5x5-2uav"))
    # optimum, policy, search, paper local, reproduction local (not run), paper global, reproduction global
    assert (
        row
        == "| paper-5x5-2uav | 22 | 25 (1.14) | 22 (1.00) | 79.4 ± 7.8 | not in the sweep | 86.6 ± 34.6 | 50.0 ± 14.1 |"
    )
    assert "test-small-00" not in text and "greedy 1.136, with search 1.000" in text


def test_the_compare_command_takes_one_of_the_two_inputs():
    done = cli("uavswarm.compare")
    assert done.returncode == 2 and done.stderr.startswith("error: give either a DQN sweep directory")
    assert done.stderr.count("\n") == 1
