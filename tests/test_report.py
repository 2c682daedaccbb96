"""``python -m uavswarm.report`` on synthetic sweeps: the numbers, the planners, partial sweeps, errors."""

import csv
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

import pytest
from scipy import stats as sps

from uavswarm.analysis.report import make_report
from uavswarm.analysis.sweep import Run, paper_grid
from uavswarm.analysis.table import build_rows, planner_yardsticks
from uavswarm.errors import UavswarmError
from uavswarm.planners.check import fly_actions
from uavswarm.planners.core import Plan, make_plan
from uavswarm.results import make_results
from uavswarm.task.maps import Map, load_map, make_map

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "RL_WARNINGS": "0", "PYTHONWARNINGS": "ignore"}
EPISODES, MAX_CYCLES = 4, 40

# best total actions per seed (None: no episode covered the map) and greedy totals (None: not covered)
BEST = {
    ("5x5", 1, "local", "proposed"): [30, 31, 35],
    ("5x5", 1, "local", "puente2022"): [40, None, None],
    ("5x5", 2, "local", "proposed"): [40, 44, 41, 52, 47],
    ("5x5", 2, "global", "proposed"): [60, 58, None, 65, 61],
    ("5x5", 2, "local", "puente2022"): [70, 75, 71, 80, 68],
    ("5x5", 2, "global", "puente2022"): [55, 55, 55, 55, 55],
    ("6x6", 2, "local", "proposed"): [90, 85, 99],
}
EVAL = {
    ("5x5", 2, "local", "proposed"): [38, None, 45, 50, None],
    ("5x5", 2, "global", "puente2022"): [61, 62, 70, 66, 64],
}


def lockstep(total: int, uavs: int, pattern=(1, 1, 2, 2, 3, 3, 0)) -> list[list[int]]:
    """Action lists of ``total`` actions in lock-step cycles (the first UAVs one action ahead)."""
    return [[pattern[k % len(pattern)] for k in range(total // uavs + (i < total % uavs))] for i in range(uavs)]


def write_run(job_dir: Path, key, best, greedy=None) -> None:
    """A results.json as uavswarm.train writes it, with the given per-seed outcomes."""
    name, uavs, mode, model = key
    layout = load_map(name, n_uavs=uavs)
    greedy = greedy or [None] * len(best)
    runs = []
    for seed, (b, g) in enumerate(zip(best, greedy)):
        episodes = []
        for e in range(EPISODES):
            covered = b is not None and e == 2
            total = b if covered else MAX_CYCLES * uavs
            episodes.append(
                {
                    "episode": e,
                    "total_actions": total,
                    "cycles": -(-total // uavs),
                    "covered": covered,
                    "coverage": 1.0 if covered else 0.5,
                    "invalid_actions": 3,
                    "return": -1.0,
                    "epsilon": 0.4,
                    "loss": 0.1,
                }
            )
        g_total = g if g is not None else MAX_CYCLES * uavs
        runs.append(
            {
                "seed": seed,
                "episodes": episodes,
                "best": None if b is None else {"episode": 2, "total_actions": b, "actions": lockstep(b, uavs)},
                "eval": {
                    "total_actions": g_total,
                    "covered": g is not None,
                    "coverage": 1.0 if g is not None else 0.3,
                    "actions": lockstep(g_total, uavs),
                },
            }
        )
    config = {
        "map": name,
        "uavs": uavs,
        "mode": mode,
        "model": {"name": model, "gamma": 0.83},
        "fidelity": {"td_target": "argmax_index"},
        "seeds": list(range(len(best))),
        "episodes": EPISODES,
        "max_cycles": MAX_CYCLES,
        "device": "cpu",
        "threads": 1,
    }
    job_dir.mkdir(parents=True)
    (job_dir / ".hydra").mkdir()
    (job_dir / "results.json").write_text(json.dumps(make_results(config, layout.to_dict(), runs)))


def plan_actions(layout: Map, total: int, covered: bool = True) -> list[list[int]]:
    """Actions that really fly ``total`` actions on ``layout`` (every UAV starting on row 0): the
    greedy planner's plan, after whole cycles of invalid moves north (covering), or its first
    ``total`` actions (not covering)."""
    base = make_plan(layout, "greedy").actions
    n = len(base)
    if not covered:
        assert total % n == 0 and total < sum(map(len, base))
        return [moves[: total // n] for moves in base]
    extra, rest = divmod(total - sum(map(len, base)), n)
    assert extra >= 0 and rest == 0 and all(r == 0 for r, _ in layout.starts), (total, n)
    return [[0] * extra + moves for moves in base]


def write_plan(
    path: Path,
    name,
    uavs,
    planner,
    total,
    covered=True,
    optimal=False,
    bound=None,
    grid=None,
    objective="total_actions",
):
    """A plan.json whose actions replay to exactly ``total`` actions (and its other figures)."""
    layout = load_map(name, n_uavs=uavs)
    try:
        flown_on = make_map(name, grid, uavs) if grid is not None else layout
    except (UavswarmError, TypeError):
        flown_on = layout  # a broken grid: the file is refused before its actions matter
    actions = plan_actions(flown_on, total, covered)
    flown = fly_actions(flown_on, actions)
    assert (flown.total_actions, flown.covered) == (total, covered)
    data = layout.to_dict()
    if grid is not None:
        data["grid"] = grid
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        json.dumps(
            {
                "map": data,
                "planner": planner,
                "objective": objective,
                "total_actions": flown.total_actions,
                "cycles": flown.cycles,
                "sum_path_lengths": flown.sum_path_lengths,
                "invalid_actions": flown.invalid_actions,
                "covered": flown.covered,
                "optimal": optimal,
                "bound": bound,
                "seconds": 0.1,
                "actions": actions,
            }
        )
    )


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    for key, best in BEST.items():
        write_run(root / "_".join([key[0], f"{key[1]}uav", key[2], key[3]]), key, best, EVAL.get(key))
    # a job that started but never finished: Hydra wrote its config, train never wrote results.json
    unfinished = root / "7x7_3uav_global_proposed" / ".hydra"
    unfinished.mkdir(parents=True)
    (unfinished / "config.yaml").write_text(
        "map: {name: 7x7}\nuavs: 3\nmode: {name: global}\nmodel: {name: proposed}\n"
    )
    plans = root / "planners"
    write_plan(plans / "exact" / "plan.json", "5x5", 2, "optimal", 30, optimal=True, bound=30)
    write_plan(plans / "greedy" / "plan.json", "5x5", 2, "greedy", 34)
    write_plan(plans / "greedy2" / "plan.json", "5x5", 2, "boustrophedon", 36)
    write_plan(plans / "cut" / "plan.json", "5x5", 2, "lucky", 20, covered=False)  # did not cover: no yardstick
    write_plan(plans / "bound" / "plan.json", "5x5", 1, "greedy", 26, bound=22)  # no proof: only a bound
    # optimal for the makespan: neither its optimality nor its bound (in cycles) is about total actions
    write_plan(plans / "makespan" / "plan.json", "5x5", 1, "optimal", 27, optimal=True, bound=27, objective="makespan")
    write_plan(plans / "makespan2" / "plan.json", "5x5", 2, "optimal", 70, optimal=True, bound=35, objective="makespan")
    other = [".....", ".....", ".....", ".....", "....."]
    write_plan(plans / "renamed" / "plan.json", "5x5", 1, "optimal", 24, optimal=True, grid=other)  # another map
    report = make_report(root)
    return root, report


def read_csv(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def num(text: str) -> float | None:
    return None if text == "" else float(text)


def test_table_has_exact_means_and_sample_stds(sweep):
    root, _ = sweep
    rows = {(r["map"], int(r["uavs"]), r["mode"], r["model"]): r for r in read_csv(root / "table.csv")}
    assert set(rows) == set(BEST)
    assert list(rows)[:6] == [k for k in BEST if k[0] == "5x5"]  # the paper's order: uavs, model, mode
    for key, best in BEST.items():
        row, done = rows[key], [b for b in best if b is not None]
        assert int(row["n_seeds"]) == len(best) and int(row["best_completed"]) == len(done)
        assert num(row["best_mean"]) == pytest.approx(statistics.mean(done), rel=1e-12)
        assert num(row["best_std"]) == (pytest.approx(statistics.stdev(done), rel=1e-12) if len(done) > 1 else None)
        greedy = [g for g in EVAL.get(key, []) if g is not None]
        assert int(row["eval_covered"]) == len(greedy)
        assert num(row["eval_mean"]) == (pytest.approx(statistics.mean(greedy)) if greedy else None)
        assert int(row["episodes"]) == EPISODES and int(row["max_cycles"]) == MAX_CYCLES
    assert rows[("5x5", 2, "global", "puente2022")]["best_std"] == "0.0"


def groups_of(map_name, uavs, which=BEST):
    return {
        f"{k[3]} {k[2]}": [v for v in vals if v is not None]
        for k, vals in BEST.items()
        if k[:2] == (map_name, uavs)
        for vals in [which.get(k, [None] * len(vals))]
    }


def test_statistics_match_scipy(sweep):
    root, _ = sweep
    stats = [r for r in read_csv(root / "stats.csv") if r["metric"] == "best"]
    shapiro = {(r["map"], r["uavs"], r["group"]): r for r in stats if r["test"] == "shapiro"}
    for key, best in BEST.items():
        values = [b for b in best if b is not None]
        rec = shapiro[(key[0], str(key[1]), f"{key[3]} {key[2]}")]
        assert int(rec["n"]) == len(values)
        if len(values) >= 3 and len(set(values)) > 1:
            ref = sps.shapiro(values)
            assert num(rec["statistic"]) == pytest.approx(ref.statistic, rel=1e-12)
            assert num(rec["p_value"]) == pytest.approx(ref.pvalue, rel=1e-9)
            assert rec["significant"] == str(ref.pvalue < 0.1)
        else:
            assert rec["p_value"] == "" and rec["note"].startswith("n/a")
    groups = groups_of("5x5", 2)
    kw = [r for r in stats if r["test"] == "kruskal" and (r["map"], r["uavs"]) == ("5x5", "2")]
    assert len(kw) == 1
    ref = sps.kruskal(*groups.values())
    assert num(kw[0]["statistic"]) == pytest.approx(ref.statistic, rel=1e-12)
    assert num(kw[0]["p_value"]) == pytest.approx(ref.pvalue, rel=1e-9)
    assert kw[0]["significant"] == str(ref.pvalue < 0.1) and int(kw[0]["n"]) == 19
    tukey = {(r["group"], r["other"]): r for r in stats if r["test"] == "tukey" and r["uavs"] == "2"}
    names = list(groups)
    ref = sps.tukey_hsd(*groups.values())
    assert len(tukey) == 6
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            rec = tukey.get((a, b))
            if rec is None:
                continue
            assert num(rec["statistic"]) == pytest.approx(ref.statistic[i, j], rel=1e-12)
            assert num(rec["p_value"]) == pytest.approx(ref.pvalue[i, j], rel=1e-9)
    # one UAV: puente2022 has a single value, so Tukey cannot use it; Kruskal still can
    one = [r for r in stats if r["uavs"] == "1"]
    kw1 = next(r for r in one if r["test"] == "kruskal")
    assert num(kw1["statistic"]) == pytest.approx(sps.kruskal([30, 31, 35], [40]).statistic)
    tk1 = next(r for r in one if r["test"] == "tukey")
    assert tk1["p_value"] == "" and "fewer than 2 values" in tk1["note"]
    # 6x6 has one configuration: a Shapiro row and nothing to compare
    assert [r["test"] for r in stats if r["map"] == "6x6"] == ["shapiro"]
    # the greedy totals get the same treatment
    greedy = [r for r in read_csv(root / "stats.csv") if r["metric"] == "eval" and r["test"] == "shapiro"]
    rec = next(r for r in greedy if r["group"] == "puente2022 global")
    assert num(rec["p_value"]) == pytest.approx(sps.shapiro([61, 62, 70, 66, 64]).pvalue, rel=1e-9)


def test_planners_beside_learned_results(sweep):
    root, report = sweep
    rows = {(r["map"], int(r["uavs"]), r["mode"], r["model"]): r for r in read_csv(root / "table.csv")}
    two = rows[("5x5", 2, "local", "proposed")]
    assert num(two["optimum"]) == 30 and two["best_planner"] == "greedy" and num(two["best_planner_actions"]) == 34
    assert num(two["best_ratio"]) == pytest.approx(statistics.mean(BEST[("5x5", 2, "local", "proposed")]) / 30)
    assert num(two["eval_ratio"]) == pytest.approx(statistics.mean([38, 45, 50]) / 30)
    assert num(two["best_planner_ratio"]) == pytest.approx(34 / 30)
    one = rows[("5x5", 1, "local", "proposed")]
    assert one["optimum"] == "" and num(one["lower_bound"]) == 22.0 and one["best_planner"] == "greedy"
    assert rows[("6x6", 2, "local", "proposed")]["optimum"] == ""
    assert any("renamed" in n and "differs" in n for n in report.notes)
    text = (root / "report.md").read_text()
    assert "## Against classical planners" in text and "30 (optimal)" in text and "≥ 22.0" in text
    assert f"≤ {statistics.mean([30, 31, 35]) / 22:.2f}" in text


def test_report_md_layout_missing_jobs_and_figures(sweep):
    root, report = sweep
    text = (root / "report.md").read_text()
    assert "| Map | UAVs | proposed Local | proposed Global | puente2022 Local | puente2022 Global |" in text
    base = next(line for line in text.splitlines() if line.startswith("| 5x5 | Baseline |"))
    assert "32.0 ± 2.6" in base and "= Local" in base and "40.0 (1/3)" in base
    two = next(line for line in text.splitlines() if line.startswith("| 5x5 | 2 |"))
    assert "44.8 ± 4.9 [×1.49]" in two and "61.0 ± 2.9 (4/5)" in two
    assert "Kruskal-Wallis" in text and "Tukey HSD" in text and "| n/a | all values are equal |" in text
    assert "7 of 50 jobs of the paper's grid are present." in text
    # beside the paper's published Table, labelled with what the sweep is (4 episodes, 40 cycles)
    assert "## Beside the paper's Table" in text and "## The paper's claims" in text
    assert "3-5 seeds, 4 episodes, 40 cycles — a smoke test, not the paper's protocol" in text
    assert {"paper", "claims"} <= set(report.files) and len(read_csv(root / "paper_comparison.csv")) == 50
    assert "9x9_3uav_global_puente2022" in text and "5x5_2uav_local_proposed," not in text
    assert "7x7_3uav_global_proposed" in text.split("without results.json")[1]
    assert len(report.missing) == 43
    figures = sorted(p.name for p in (root / "figures").glob("*.png"))
    assert figures == [
        "best_total_actions.png",
        "curves_5x5.png",
        "curves_6x6.png",
        "paths_5x5_1uav.png",
        "paths_5x5_2uav.png",
        "paths_6x6_2uav.png",
    ]
    for name in figures:
        assert f"](figures/{name})" in text
        assert (root / "figures" / name).stat().st_size > 5000


def test_runs_of_one_configuration_pool_and_conflicts_are_one_line(tmp_path):
    key = ("5x5", 2, "local", "proposed")
    write_run(tmp_path / "a", key, [40, 44])
    b = tmp_path / "b"
    write_run(b, key, [50, 52, 60])
    res = json.loads((b / "results.json").read_text())
    for i, run in enumerate(res["runs"]):
        run["seed"] = 2 + i
    res["config"]["seeds"] = [2, 3, 4]
    (b / "results.json").write_text(json.dumps(res))
    report = make_report(tmp_path, figures=False)
    assert len(report.rows) == 1 and report.rows[0].best_values == [40, 44, 50, 52, 60]
    res["config"]["episodes"] = 30
    (b / "results.json").write_text(json.dumps(res))
    proc = report_cli(tmp_path)
    assert proc.returncode == 2 and "different settings" in proc.stderr and "episodes 4 vs 30" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def report_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "uavswarm.report", *map(str, args)],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize("case", ["empty", "missing", "unfinished_only", "not_a_dir"])
def test_user_errors_give_one_line_and_exit_2(tmp_path, case):
    target = tmp_path / "sweep"
    if case == "empty":
        target.mkdir()
    elif case == "unfinished_only":
        (target / "job" / ".hydra").mkdir(parents=True)
        (target / "broken").mkdir()
        (target / "broken" / "results.json").write_text("{not json")
    elif case == "not_a_dir":
        target.write_text("x")
    proc = report_cli(target)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert ("not found" if case in ("missing", "not_a_dir") else "no finished runs") in lines[0]
    assert "Traceback" not in proc.stderr
    if case == "unfinished_only":
        assert "1 unfinished job director" in lines[0]


def test_unreadable_results_are_listed_not_fatal(tmp_path):
    write_run(tmp_path / "ok", ("5x5", 1, "local", "proposed"), [30, 32, 31])
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "results.json").write_text('{"runs": 3}')
    proc = report_cli(tmp_path, "--no-figures")
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "report.md").read_text()
    assert "## Skipped files" in text
    assert f"- {tmp_path / 'bad' / 'results.json'}: not a uavswarm results file (no 'config', 'map', 'summary')" in text
    assert "1 file(s) skipped" in proc.stdout
    assert not (tmp_path / "figures").exists()


def test_unreadable_plans_are_listed_not_fatal(tmp_path):
    write_run(tmp_path / "ok", ("5x5", 2, "local", "proposed"), [30, 32, 31])
    write_plan(tmp_path / "planners" / "good" / "plan.json", "5x5", 2, "optimal", 22, optimal=True, bound=22)
    (tmp_path / "planners" / "keys").mkdir()
    (tmp_path / "planners" / "keys" / "plan.json").write_text('{"planner": "greedy"}')
    (tmp_path / "planners" / "json").mkdir()
    (tmp_path / "planners" / "json" / "plan.json").write_text("{not json")
    write_plan(tmp_path / "planners" / "map" / "plan.json", "5x5", 2, "greedy", 30, grid=5)
    report = make_report(tmp_path, figures=False)
    skipped = [(str(p.relative_to(tmp_path / "planners")), why) for p, why in report.skipped]
    assert [p for p, _ in skipped] == ["json/plan.json", "keys/plan.json", "map/plan.json"]
    assert skipped[0][1].startswith("cannot read the plan file: ")
    assert skipped[1][1].startswith("not a plan file (missing map, objective, total_actions")
    assert skipped[2][1].startswith("not a plan file (bad map: ")
    text = (tmp_path / "report.md").read_text()
    assert "## Skipped files" in text and f"- {tmp_path / 'planners' / 'json' / 'plan.json'}: cannot read" in text
    assert read_csv(tmp_path / "table.csv")[0]["optimum"] == "22"


def test_paper_grid_is_fifty_jobs_with_unique_directories():
    grid = paper_grid()
    assert len(grid) == 50 and len({k.label for k in grid}) == 50
    assert not [k for k in grid if k.uavs == 1 and k.mode == "global"]


def test_a_heuristic_that_meets_the_bound_is_optimal_and_still_the_best_planner():
    layout = load_map("5x5", n_uavs=2)

    def plan(name, total, optimal=False, bound=None, objective="total_actions"):
        return Plan(layout, name, objective, [], total, total // 2, total, True, 0, optimal, bound, 0.1)

    config = {"map": "5x5", "uavs": 2, "mode": "local", "model": {"name": "proposed"}}
    rows = build_rows([Run(Path("run"), {"config": config, "map": layout.to_dict(), "runs": []})])
    plans = [
        plan("greedy", 22, optimal=True, bound=18),  # met its own bound and says optimal: still a heuristic
        plan("optimal", 22, optimal=True, bound=22),
        plan("sweep", 37),
        plan("optimal", 21, optimal=True, bound=11, objective="makespan"),  # bound in cycles: not a total
    ]
    y = planner_yardsticks({Path(f"{i}/plan.json"): p for i, p in enumerate(plans)}, rows)[0][("5x5", 2)]
    assert (y.optimum, y.optimum_plan.planner, y.lower_bound) == (22, "optimal", 22)
    assert y.best.planner == "greedy" and y.ratio(y.best.total_actions) == 1.0
    no_proof = {Path("greedy/plan.json"): plan("greedy", 25, bound=18), Path("sweep/plan.json"): plans[2]}
    y = planner_yardsticks(no_proof, rows)[0][("5x5", 2)]  # no proof: only a bound
    assert y.optimum is None and y.lower_bound == 18 and y.best.planner == "greedy"
