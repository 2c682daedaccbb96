"""Readers validate before they trust: results.json, plan.json and timing.json, each bad file
skipped with its path and one line of reason; the report and the comparison written all or none."""

import copy
import json
import math
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_report import ENV, ROOT, lockstep, write_plan, write_run

from uavswarm.analysis import compare as compare_module
from uavswarm.analysis import figures as figures_module
from uavswarm.analysis import report as report_module
from uavswarm.analysis import writers
from uavswarm.analysis.compare import compare, write_comparison
from uavswarm.analysis.report import make_report
from uavswarm.analysis.sweep import scan
from uavswarm.analysis.table import TABLE_COLUMNS, planner_yardsticks
from uavswarm.errors import UavswarmError
from uavswarm.planners import make_plan
from uavswarm.planners import write_plan as write_plan_file
from uavswarm.planners.check import fly_actions
from uavswarm.planners.plan_file import PlanFileError, read_plan
from uavswarm.results import ResultsError, read_results, read_timing, write_json_atomic
from uavswarm.task.maps import PAPER_MAPS, load_map, make_map

KEY = ("5x5", 2, "local", "proposed")


def good_results(tmp_path: Path) -> dict:
    """A valid results.json (as write_run in test_report.py writes it), parsed."""
    write_run(tmp_path / "template", KEY, [30, 33, None], [28, None, 31])
    return json.loads((tmp_path / "template" / "results.json").read_text())


def one_line(error: Exception) -> str:
    text = str(error)
    assert "\n" not in text
    return text


# ---------------------------------------------------------------- results.json


def set_path(data: dict, path: tuple, value) -> None:
    for key in path[:-1]:
        data = data[key]
    data[path[-1]] = value


BAD_RESULTS = {
    "no runs": (("runs",), [], "runs must be a non-empty list, got []"),
    "string total": (
        ("runs", 0, "episodes", 1, "total_actions"),
        "80",
        'runs[0].episodes[1].total_actions must be a non-negative integer, got "80"',
    ),
    "action -1": (
        ("runs", 0, "best", "actions", 0, 0),
        -1,
        "runs[0].best.actions[0][0] must be an action code 0..4, got -1",
    ),
    "action 5": (("runs", 1, "eval", "actions", 1, 3), 5, "runs[1].eval.actions[1][3] must be an action code 0..4"),
    "negative best": (
        ("runs", 0, "best", "total_actions"),
        -1,
        "runs[0].best.total_actions must be a positive integer, got -1",
    ),
    "bool seed": (("runs", 1, "seed"), True, "runs[1].seed must be a non-negative integer, got true"),
    "negative seed": (("runs", 1, "seed"), -2, "runs[1].seed must be a non-negative integer, got -2"),
    "float count": (("runs", 0, "episodes", 0, "cycles"), 40.0, "runs[0].episodes[0].cycles must be a non-negative"),
    "NaN coverage": (("runs", 0, "episodes", 0, "coverage"), math.nan, "coverage must be a finite number, got NaN"),
    "infinite loss": (("runs", 2, "episodes", 3, "loss"), math.inf, "runs[2].episodes[3].loss must be a finite number"),
    "coverage above 1": (("runs", 0, "eval", "coverage"), 1.5, "runs[0].eval.coverage must be a number in [0, 1]"),
    "covered not bool": (("runs", 0, "episodes", 2, "covered"), 1, "runs[0].episodes[2].covered must be true or false"),
    "NaN in config": (("config", "model", "gamma"), math.nan, "config.model.gamma is NaN: strict JSON has no NaN"),
    "best not the fewest": (
        ("runs", 0, "best"),
        None,
        "runs[0].best is null but episode 2 covered the map",
    ),
    "summary disagrees": (
        ("summary", "best_total_actions", "mean"),
        12.0,
        "summary.best_total_actions.mean is 12.0 but the runs give 31.5",
    ),
    "actions do not add up": (
        ("runs", 0, "best", "actions"),
        lockstep(29, 2),
        "runs[0].best.actions lists 29 actions but total_actions is 30",
    ),
    "one UAV missing": (("map", "starts"), [[0, 0]], "map.starts must list one cell per UAV (2), got 1"),
    "no summary": (("summary",), None, "summary must be an object, got null"),
}


@pytest.mark.parametrize("case", BAD_RESULTS)
def test_a_bad_results_file_is_one_line_naming_path_and_problem(tmp_path, case):
    where, value, message = BAD_RESULTS[case]
    data = good_results(tmp_path)
    set_path(data, where, value)
    path = tmp_path / "run" / "results.json"
    path.parent.mkdir()
    path.write_text(json.dumps(data))  # Python writes NaN and Infinity as the old writer did
    with pytest.raises(ResultsError) as caught:
        read_results(path)
    assert one_line(caught.value).startswith(f"{path}: ")
    assert message in caught.value.reason, caught.value.reason


def test_a_good_results_file_reads_back_unchanged(tmp_path):
    data = good_results(tmp_path)
    assert read_results(tmp_path / "template") == data


@pytest.mark.parametrize("text", ["", '{"config": {"map": "5x5"', "[1, 2", "\x00\xff"])
def test_a_truncated_results_file_is_one_line(tmp_path, text):
    path = tmp_path / "results.json"
    path.write_text(text)
    with pytest.raises(ResultsError) as caught:
        read_results(path)
    assert one_line(caught.value).startswith(f"{path}: not valid JSON (truncated or corrupt?)")


def bad_sweep(root: Path) -> dict[str, str]:
    """A sweep with one good run and four bad results.json files; returns the expected reasons."""
    write_run(root / "good", KEY, [30, 33, 31])
    template = json.loads((root / "good" / "results.json").read_text())
    cases = {
        "empty_runs": (("runs",), [], "runs must be a non-empty list, got []"),
        "string": (
            ("runs", 0, "best", "total_actions"),
            "30",
            'best.total_actions must be a positive integer, got "30"',
        ),
        "minus_one": (("runs", 1, "eval", "actions", 0, 0), -1, "eval.actions[0][0] must be an action code 0..4"),
    }
    expected = {}
    for name, (where, value, reason) in cases.items():
        data = copy.deepcopy(template)
        set_path(data, where, value)
        (root / name).mkdir()
        (root / name / "results.json").write_text(json.dumps(data))
        expected[name] = reason
    (root / "truncated").mkdir()
    text = (root / "good" / "results.json").read_text()
    (root / "truncated" / "results.json").write_text(text[: len(text) // 2])
    expected["truncated"] = "not valid JSON (truncated or corrupt?)"
    return expected


def test_the_report_skips_bad_results_and_lists_each_with_its_reason(tmp_path):
    expected = bad_sweep(tmp_path)
    report = make_report(tmp_path, figures=False)
    assert len(report.rows) == 1 and report.rows[0].best_values == [30, 33, 31]  # the good run only
    skipped = {p.parent.name: why for p, why in report.skipped}
    assert set(skipped) == set(expected)
    for name, reason in expected.items():
        assert reason in skipped[name], (name, skipped[name])
    text = (tmp_path / "report.md").read_text()
    section = text.split("## Skipped files")[1]
    for name in expected:
        assert f"- {tmp_path / name / 'results.json'}: {skipped[name]}" in section


def test_nothing_valid_left_stops_with_one_line(tmp_path):
    bad_sweep(tmp_path)
    (tmp_path / "good" / "results.json").unlink()
    done = subprocess.run([sys.executable, "-m", "uavswarm.report", str(tmp_path)], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and "Traceback" not in done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith(f"error: no finished runs in {tmp_path}: no valid results.json of uavswarm.train (")
    assert f"4 results.json skipped, the first {tmp_path / 'empty_runs' / 'results.json'}: runs must be" in line
    assert not (tmp_path / "report.md").exists() and not list(tmp_path.glob(".staging-*"))


# ---------------------------------------------------------------- write_json_atomic


def test_json_files_are_strict_and_a_nan_writes_nothing(tmp_path):
    path = tmp_path / "results.json"
    write_json_atomic(path, {"runs": [{"loss": 0.5}]})
    before = path.read_text()
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(UavswarmError) as caught:
            write_json_atomic(path, {"runs": [{"loss": 0.5}, {"loss": bad}]})
        assert one_line(caught.value).startswith(f"{path}: cannot write runs[1].loss = ")
        assert "JSON has no NaN or infinity" in str(caught.value)
    assert path.read_text() == before and sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]
    json.loads(before, parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}"))


# ---------------------------------------------------------------- plan.json


def plan_file(tmp_path: Path, name="5x5", uavs=2, total=22, **changes) -> Path:
    """A valid plan.json (the greedy plan padded to ``total``), then ``changes`` written over it."""
    path = tmp_path / "plans" / f"{name}_{uavs}" / "plan.json"
    write_plan(path, name, uavs, "optimal", total, optimal=True, bound=total)
    data = json.loads(path.read_text())
    data.update(changes)
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({"total_actions": 1}, "its actions replay to total_actions 22, not the 1 it claims"),
        ({"cycles": 10}, "its actions replay to cycles 11, not the 10 it claims"),
        ({"invalid_actions": 3}, "its actions replay to invalid_actions 0, not the 3 it claims"),
        ({"sum_path_lengths": 5}, "its actions replay to sum_path_lengths 22, not the 5 it claims"),
        ({"covered": False, "optimal": False}, "its actions replay to covered true, not the false it claims"),
        ({"total_actions": math.nan}, "total_actions must be a non-negative integer, got NaN"),
        ({"total_actions": math.inf}, "total_actions must be a non-negative integer, got Infinity"),
        ({"total_actions": -22}, "total_actions must be a non-negative integer, got -22"),
        ({"total_actions": 22.5}, "total_actions must be a non-negative integer, got 22.5"),
        ({"total_actions": "22"}, 'total_actions must be a non-negative integer, got "22"'),
        ({"cycles": -math.inf}, "cycles must be a non-negative integer, got -Infinity"),
        ({"sum_path_lengths": True}, "sum_path_lengths must be a non-negative integer, got true"),
        ({"invalid_actions": -1}, "invalid_actions must be a non-negative integer, got -1"),
        ({"bound": math.nan}, "bound must be a non-negative integer or null, got NaN"),
        ({"bound": -3}, "bound must be a non-negative integer or null, got -3"),
        ({"bound": 30}, "its bound 30 exceeds its own total_actions 22: not a lower bound"),
        ({"seconds": math.nan}, "seconds must be a finite non-negative number, got NaN"),
        ({"objective": "speed"}, "objective must be one of total_actions, makespan, sum_of_lengths"),
        ({"actions": [[1, 2], [9]]}, "actions[1][0] must be an action code 0..4, got 9"),
        ({"actions": [[1, 2]]}, "actions must hold one list per UAV (2), got 1 list(s)"),
        (
            {"actions": [[2], [1, 1]]},
            "its actions do not replay: cycle 1: the plan lists actions for UAVs",
        ),
    ],
)
def test_a_plan_that_lies_or_has_bad_figures_is_refused_in_one_line(tmp_path, changes, reason):
    path = plan_file(tmp_path, **changes)
    with pytest.raises(PlanFileError) as caught:
        read_plan(path)
    assert one_line(caught.value) == f"{path}: {caught.value.reason}"
    assert caught.value.reason.startswith(reason), caught.value.reason


def test_a_plan_claiming_one_action_is_never_the_optimum(tmp_path):
    write_run(tmp_path / "run", KEY, [30, 33, 31])
    liar = plan_file(tmp_path, total_actions=1, cycles=1, sum_path_lengths=1)
    honest = tmp_path / "plans" / "greedy" / "plan.json"
    write_plan(honest, "5x5", 2, "greedy", 24)
    found = scan(tmp_path)
    assert list(found.plans) == [honest]
    assert found.skipped == [(liar, "its actions replay to total_actions 22, not the 1 it claims")]
    report = make_report(tmp_path, figures=False)
    y = planner_yardsticks(found.plans, report.rows)[0][("5x5", 2)]
    assert y.optimum is None and y.best.total_actions == 24
    table = (tmp_path / "table.csv").read_text().splitlines()
    assert table[1].split(",")[TABLE_COLUMN["optimum"]] == ""
    assert (
        f"- {liar}: its actions replay to total_actions 22, not the 1 it claims" in (tmp_path / "report.md").read_text()
    )


TABLE_COLUMN = {name: i for i, name in enumerate(TABLE_COLUMNS)}


def test_the_planners_own_plans_still_read_back(tmp_path):
    for planner in ("greedy", "partition", "boustrophedon"):
        for n in (1, 2, 3):
            plan = make_plan(load_map("7x7", n_uavs=n), planner)
            path = tmp_path / f"{planner}{n}" / "plan.json"
            path.parent.mkdir()
            write_plan_file(path.parent, plan)
            assert read_plan(path) == plan


# ---------------------------------------------------------------- the torch-free replay


def lockstep_prefix(sequence: list[int], n: int, t: int) -> list[list[int]]:
    """The first ``t`` actions of ``sequence``, taken in cycle order, as per-UAV lists."""
    lists = [[] for _ in range(n)]
    for j in range(t):
        lists[j % n].append(sequence[j])
    return lists


def random_plans(seed: int, count: int):
    """(map, actions, hover) triples: episodes of random moves, some covering, some cut at a
    cycle's end, on maps with obstacles, several starts, and starts that already cover."""
    rng = random.Random(seed)
    maps = [
        load_map("5x5", n_uavs=2),
        load_map("6x6", n_uavs=3),
        make_map("l", ["...", "#..", "..."], 3),
        make_map("pair", ["..", ".#"], 2, [[0, 0], [1, 0]]),
        make_map("done", ["..", ".#"], 3, [[0, 0], [0, 1], [1, 0]]),  # the starts cover it
        make_map("dot", ["."], 1),
    ]
    for _ in range(count):
        layout = rng.choice(maps)
        n, hover = len(layout.starts), rng.random() < 0.5
        sequence = [rng.randrange(5 if hover else 4) for _ in range(rng.randint(0, 240))]
        length = len(sequence) - len(sequence) % n  # not covering: whole cycles
        for t in range(1, len(sequence) + 1):
            try:
                if fly_actions(layout, lockstep_prefix(sequence, n, t)).covered:
                    length = t
                    break
            except UavswarmError:
                continue  # a partial cycle that does not complete coverage is no episode
        yield layout, lockstep_prefix(sequence, n, length), hover


def test_fly_actions_agrees_with_the_environment_on_random_plans():
    from uavswarm.task.replay import replay  # torch: the analysis never imports this

    covering = 0
    for layout, actions, hover in random_plans(seed=7, count=150):
        mine, env = fly_actions(layout, actions), replay(layout, actions, hover=hover)
        figures = ("total_actions", "cycles", "covered", "invalid_actions")
        assert [getattr(mine, f) for f in figures] == [getattr(env, f) for f in figures], (layout.name, actions)
        assert mine.coverage == pytest.approx(env.coverage, abs=1e-6)
        covering += mine.covered
    assert 30 < covering < 150  # both kinds were tried


def test_fly_actions_refuses_what_the_environment_refuses():
    from uavswarm.task.replay import replay

    layout = load_map("5x5", n_uavs=2)
    plan = make_plan(layout, "greedy").actions
    bad = [
        [plan[0] + [1], plan[1] + [1]],  # goes on after coverage completed
        [plan[0][:3], plan[1][:5]],  # UAV 1 ahead of UAV 0
        [plan[0], plan[1][:-3]],  # UAV 1 stops early
        [plan[0]],  # one list for two UAVs
    ]
    for actions in bad:
        with pytest.raises(UavswarmError) as mine:
            fly_actions(layout, actions)
        with pytest.raises(UavswarmError) as env:
            replay(layout, actions)
        assert str(mine.value) == str(env.value)


@pytest.mark.parametrize("name", PAPER_MAPS)
def test_fly_actions_gives_every_planner_figure(name):
    for n in (1, 2, 3):
        for planner in ("greedy", "partition", "boustrophedon"):
            plan = make_plan(load_map(name, n_uavs=n), planner)
            flown = fly_actions(plan.map, plan.actions)
            for figure in ("total_actions", "cycles", "covered", "invalid_actions", "sum_path_lengths"):
                assert getattr(flown, figure) == getattr(plan, figure), (name, n, planner, figure)


# ---------------------------------------------------------------- timing.json


@pytest.fixture
def dqn_sweep(tmp_path):
    dqn = tmp_path / "dqn"
    for mode in ("global", "local"):
        write_run(dqn / f"5x5_2uav_{mode}_dqn", ("5x5", 2, mode, "dqn"), [30] * 3, [24, 26, 22])
    write_plan(dqn / "planners" / "a" / "plan.json", "5x5", 2, "optimal", 22, optimal=True, bound=22)
    return dqn


@pytest.mark.parametrize(
    ("text", "note"),
    [
        ('{"train_seconds": 61.', "not valid JSON (truncated or corrupt?)"),
        ("", "not valid JSON (truncated or corrupt?)"),
        ('{"train_seconds": -4.0, "seeds": 3}', "train_seconds must be a number >= 0, got -4.0"),
        ('{"train_seconds": NaN, "seeds": 3}', "train_seconds must be a finite number, got NaN"),
        ('{"train_seconds": Infinity, "seeds": 3}', "train_seconds must be a finite number, got Infinity"),
        ('{"train_seconds": "61", "seeds": 3}', 'train_seconds must be a finite number, got "61"'),
        ('{"train_seconds": 61.5, "seeds": 0}', "seeds must be a positive integer, got 0"),
        ('{"train_seconds": 61.5, "seeds": 3, "resumed": "no"}', 'resumed must be true or false, got "no"'),
        ('{"seeds": 3}', "not a uavswarm timing file (no 'train_seconds')"),
        ("[61.5]", "not a uavswarm timing file (not a JSON object but [61.5])"),
        ('{"train_seconds": 61.5, "seeds": 3, "resumed": true}', "the run was resumed: its 62 s count only since"),
        ('{"train_seconds": 61.5, "seeds": 5}', "it times 5 seed(s) but results.json holds 3"),
    ],
)
def test_a_bad_timing_file_means_no_time_known_and_a_note(dqn_sweep, text, note):
    good, bad = dqn_sweep / "5x5_2uav_global_dqn", dqn_sweep / "5x5_2uav_local_dqn"
    (good / "timing.json").write_text('{"train_seconds": 40.25, "seeds": 3}')  # an older file: no "resumed"
    (bad / "timing.json").write_text(text)
    result = compare(dqn_sweep)
    seconds = {r["mode"]: r["train_seconds"] for r in result.records}
    assert seconds == {"global": 40.25, "local": None}
    (line,) = [n for n in result.notes if "timing.json" in n]
    assert line.startswith(f"{bad / 'timing.json'}: ") and note in line, line
    assert line.endswith("; the training time of 5x5_2uav_local_dqn is unknown")
    text = write_comparison(dqn_sweep)
    assert f"- {line}" in text and (dqn_sweep / "comparison.md").read_text() == text


def test_read_timing_returns_resumed_false_for_older_files(tmp_path):
    (tmp_path / "timing.json").write_text('{"train_seconds": 3, "seeds": 1}')
    assert read_timing(tmp_path) == {"train_seconds": 3, "seeds": 1, "resumed": False}


def test_a_missing_timing_file_is_a_note(dqn_sweep):
    result = compare(dqn_sweep)
    assert all(r["train_seconds"] is None for r in result.records)
    assert [n.split(": ")[1] for n in result.notes] == [
        f"missing; the training time of 5x5_2uav_{mode}_dqn is unknown" for mode in ("local", "global")
    ]


def test_the_comparison_skips_a_lying_plan(dqn_sweep):
    liar = plan_file(dqn_sweep, uavs=2, total_actions=1, cycles=1, sum_path_lengths=1)
    result = compare(dqn_sweep)
    assert all(r["optimum"] == 22 for r in result.records)  # the honest plan's
    assert f"{liar}: skipped: its actions replay to total_actions 22, not the 1 it claims" in result.notes


# ---------------------------------------------------------------- all or none


REPORT_FILES = ("table.csv", "stats.csv", "report.md")


def snapshot(directory: Path) -> dict[str, bytes]:
    """Every file of the report (figures included) and its bytes."""
    files = {name: (directory / name).read_bytes() for name in REPORT_FILES if (directory / name).exists()}
    for png in sorted((directory / "figures").glob("*")):
        files[f"figures/{png.name}"] = png.read_bytes()
    return files


@pytest.fixture(scope="module")
def reported(tmp_path_factory):
    """A sweep with a finished report (figures drawn), kept as the "previous outputs"."""
    root = tmp_path_factory.mktemp("reported")
    write_run(root / "a", KEY, [30, 33, 31], [28, None, 31])
    write_run(root / "b", ("5x5", 1, "local", "proposed"), [25, 27, 26])
    make_report(root)
    return root


@pytest.fixture
def sweep_copy(reported, tmp_path):
    """A fresh copy of the reported sweep, with one more run so that a new report would differ."""
    root = tmp_path / "sweep"
    shutil.copytree(reported, root)
    write_run(root / "c", ("6x6", 2, "global", "proposed"), [50, 52, 51])
    return root


def raiser(*args, **kwargs):
    raise RuntimeError("boom")


@pytest.mark.parametrize(
    "where",
    ["statistics", "figure", "markdown", "publish"],
)
def test_a_report_failing_midway_keeps_the_previous_outputs(sweep_copy, monkeypatch, where):
    before = snapshot(sweep_copy)
    assert set(before) >= {*REPORT_FILES, "figures/best_total_actions.png"}
    if where == "statistics":
        monkeypatch.setattr(report_module, "statistics_records", raiser)  # after table.csv is written
    elif where == "figure":
        monkeypatch.setattr(figures_module, "learning_curves", raiser)  # after the box plots are drawn
    elif where == "markdown":
        monkeypatch.setattr(report_module, "markdown", raiser)  # after every figure
    else:
        calls = []
        real = os.replace

        def flaky(src, dst):  # the third move (report.md after the two CSVs) fails
            calls.append(dst)
            if len(calls) == 3:
                raise OSError("disk full")
            return real(src, dst)

        monkeypatch.setattr(writers.os, "replace", flaky)
    with pytest.raises((RuntimeError, OSError)):
        make_report(sweep_copy)
    assert snapshot(sweep_copy) == before
    assert not list(sweep_copy.glob(".staging-*"))


def test_a_successful_report_replaces_every_output_and_the_figures_folder(sweep_copy):
    before = snapshot(sweep_copy)
    (sweep_copy / "figures" / "stale.png").write_bytes(b"old")
    make_report(sweep_copy)
    after = snapshot(sweep_copy)
    assert "figures/stale.png" not in after and "figures/paths_6x6_2uav.png" in after
    assert all(after[name] != before[name] for name in ("table.csv", "report.md"))
    assert not list(sweep_copy.glob(".staging-*"))


@pytest.mark.parametrize("where", ["csv", "publish"])
def test_a_comparison_failing_midway_keeps_the_previous_files(dqn_sweep, monkeypatch, where):
    write_comparison(dqn_sweep)
    before = {n: (dqn_sweep / n).read_bytes() for n in ("comparison.csv", "comparison.md")}
    (dqn_sweep / "5x5_2uav_global_dqn" / "timing.json").write_text('{"train_seconds": 9.0, "seeds": 3}')
    if where == "csv":

        def half_then_fail(path, columns, records):
            path.write_text("map,uavs\n5x5")
            raise RuntimeError("boom")

        monkeypatch.setattr(compare_module, "write_csv", half_then_fail)
    else:
        real, calls = os.replace, []

        def flaky(src, dst):  # comparison.csv is in place, comparison.md fails
            calls.append(dst)
            if len(calls) == 2:
                raise OSError("disk full")
            return real(src, dst)

        monkeypatch.setattr(writers.os, "replace", flaky)
    with pytest.raises((RuntimeError, OSError)):
        write_comparison(dqn_sweep)
    assert {n: (dqn_sweep / n).read_bytes() for n in before} == before
    assert not list(dqn_sweep.glob(".staging-*"))
