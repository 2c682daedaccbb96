"""The benchmark suite (``uavswarm.task.suite``) and its baselines (``uavswarm.planners.baselines``)."""

import csv
import importlib.util
from pathlib import Path

import pytest

from uavswarm.errors import MapError
from uavswarm.planners import baselines
from uavswarm.planners.core import make_plan
from uavswarm.task.generator import MapSpec, generate_map
from uavswarm.task.maps import PAPER_MAPS, load_map
from uavswarm.task.suite import (
    CASES,
    TEST_SEEDS,
    TRAINING_SEED_LIMIT,
    VALIDATION_SEEDS,
    case,
    cases,
    held_out,
)

HAS_ORTOOLS = importlib.util.find_spec("ortools") is not None


def size_class(item):
    return "small" if item.name.split("-")[1] == "small" else "large"


def test_the_splits_have_their_counts_and_size_classes():
    assert len(cases("paper")) == 15 and len(cases("test")) == 48 and len(cases("validation")) == 12
    assert len(cases()) == len(CASES) == 75
    assert {(c.paper_map, c.uavs) for c in cases("paper")} == {(m, n) for m in PAPER_MAPS for n in (1, 2, 3)}
    for split, per_class in (("test", 24), ("validation", 6)):
        for name in ("small", "large"):
            group = [c for c in cases(split) if size_class(c) == name]
            assert len(group) == per_class
            sizes = {(c.spec.height, c.spec.width) for c in group}
            uavs = {c.uavs for c in group}
            if name == "small":
                assert all(6 <= h <= 10 and 6 <= w <= 10 for h, w in sizes)
                assert uavs <= {1, 2, 3}
            else:
                assert all(h >= 12 and w >= 12 for h, w in sizes) and max(h * w for h, w in sizes) >= 32 * 32
                assert uavs <= set(range(2, 9))
    test = cases("test")
    assert {(7, 9), (8, 10)} <= {(c.spec.height, c.spec.width) for c in test}
    assert {(c.spec.shape, c.spec.launch) for c in test} == {
        (s, k) for s in ("cells", "blocks", "walls", "mixed") for k in ("corner", "anywhere", "spread")
    }
    assert all(0.05 <= c.spec.density <= 0.3 for c in test)
    assert len({c.uavs for c in test if size_class(c) == "large"}) >= 4


def test_names_are_unique_and_case_finds_them():
    names = [c.name for c in CASES]
    assert len(set(names)) == len(names)
    assert case("test-large-03").split == "test" and case("paper-9x9-3uav").paper_map == "9x9"
    with pytest.raises(MapError, match="unknown suite case 'nope'"):
        case("nope")
    with pytest.raises(MapError, match="unknown split 'train'"):
        cases("train")


def test_every_map_is_valid_and_distinct():
    layouts = {c.name: c.layout() for c in CASES}  # make_map validates each (reachability included)
    for item in CASES:
        layout = layouts[item.name]
        assert len(layout.starts) == item.uavs
        if item.spec is not None:
            assert (layout.height, layout.width) == (item.spec.height, item.spec.width)
    generated = [(tuple(layouts[c.name].grid), tuple(layouts[c.name].starts)) for c in CASES if c.spec]
    assert len(set(generated)) == len(generated)
    assert layouts["paper-8x8-2uav"].grid == load_map("8x8", 2).grid


def test_seeds_lie_outside_the_training_range():
    test_seeds = [c.spec.seed for c in cases("test")]
    validation_seeds = [c.spec.seed for c in cases("validation")]
    assert test_seeds == list(range(TEST_SEEDS, TEST_SEEDS + 48))
    assert validation_seeds == list(range(VALIDATION_SEEDS, VALIDATION_SEEDS + 12))
    assert min(test_seeds + validation_seeds) >= TRAINING_SEED_LIMIT


def test_held_out_knows_every_suite_map_and_no_training_map():
    assert all(held_out(c.layout()) for c in CASES)
    renamed = generate_map(case("validation-small-02").spec, "another name")
    assert held_out(renamed)  # the grid and starts decide, not the name
    for seed in range(5):
        assert not held_out(generate_map(MapSpec(8, 8, 0.2, "mixed", "corner", 2, seed)))
    assert not held_out(load_map("5x5", 4))  # the paper's grid with another number of UAVs


TINY = ("paper-5x5-2uav", "test-small-00")


def run(tmp_path, *extra):
    out = tmp_path / "baselines.csv"
    baselines.main(["--split", "paper,test", "--only", *TINY, "--time-limit", "5", "--out", str(out), *extra])
    return out


@pytest.mark.skipif(not HAS_ORTOOLS, reason="the optimal planner needs OR-Tools")
def test_the_rows_match_make_plan_and_a_rerun_keeps_them(tmp_path, capsys):
    out = run(tmp_path)
    rows = baselines.read_baselines(out)
    assert set(rows) == {(name, p) for name in TINY for p in ("optimal", "greedy", "partition", "boustrophedon")}
    for (name, planner), row in rows.items():
        layout = case(name).layout()
        options = {"workers": 1} if planner == "optimal" else {}
        plan = make_plan(layout, planner, time_limit=5, **options)
        assert row["total_actions"] == plan.total_actions and row["cycles"] == plan.cycles
        assert row["bound"] == plan.bound and row["optimal"] is plan.optimal
        assert (row["height"], row["width"], row["free_cells"], row["uavs"]) == (
            layout.height, layout.width, layout.free_cells, len(layout.starts)
        )  # fmt: skip
        assert isinstance(row["seconds"], float) and row["error"] == ""
    printed = capsys.readouterr().out.splitlines()
    assert len([line for line in printed if "mean ratio" not in line]) == 8
    # the summary: per split and planner, the mean ratio to the proven optimum (else the best bound)
    summary = [line for line in printed if "mean ratio" in line]
    assert len(summary) == 2 * 4 and any("optimal" in line and " 1.000 " in line for line in summary)

    # a rerun keeps every row (even an edited one) and computes only what is missing
    with out.open(newline="") as file:
        kept = list(csv.DictReader(file))
    kept[0]["total_actions"] = "999"
    dropped = kept.pop()
    with out.open("w", newline="") as file:
        writer = csv.DictWriter(file, baselines.COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(kept)
    run(tmp_path)
    printed = [line for line in capsys.readouterr().out.splitlines() if "mean ratio" not in line]
    assert len(printed) == 1 and printed[0].startswith(f"[baselines] {dropped['case']} {dropped['planner']}: ")
    again = baselines.read_baselines(out)
    assert again[(kept[0]["case"], kept[0]["planner"])]["total_actions"] == 999
    assert again[(dropped["case"], dropped["planner"])]["total_actions"] == int(dropped["total_actions"])
    assert len(again) == 8 and not list(tmp_path.glob("*.tmp"))


def test_more_planners_add_their_rows_and_their_ratios(tmp_path, capsys):
    out = run(tmp_path, "--planners", "greedy")
    run(tmp_path, "--planners", "stc,improve")
    rows = baselines.read_baselines(out)
    assert {p for _, p in rows} == {"greedy", "stc", "improve"}
    items = [case(name) for name in TINY]
    for line in baselines.ratio_lines(baselines.read_rows(out), items):
        split, planner, ratio = line.split()[1], line.split()[2], float(line.split()[-4])
        values = [rows[(c.name, planner)] for c in items if c.split == split]
        expected = []
        for r in values:
            mine = [rows[(r["case"], p)] for p in ("greedy", "stc", "improve")]
            proven = [m["total_actions"] for m in mine if m["optimal"]]
            expected.append(r["total_actions"] / (min(proven) if proven else max(m["bound"] for m in mine)))
        assert ratio == pytest.approx(sum(expected) / len(expected), abs=5e-4)


def test_bad_input_is_one_line_and_status_2(tmp_path, capsys):
    for args in (["--only", "nope"], ["--time-limit", "0"], ["--split", "train"], ["--planners", "policy"]):
        with pytest.raises(SystemExit) as stopped:
            baselines.main([*args, "--out", str(tmp_path / "b.csv")])
        assert stopped.value.code == 2
        assert len(capsys.readouterr().err.splitlines()) == 1
    assert not (tmp_path / "b.csv").exists()


def test_the_suite_document_lists_every_case():
    text = (Path(__file__).resolve().parent.parent / "docs" / "generalist" / "suite.md").read_text()
    for item in CASES:
        layout = item.layout()
        assert f"| {item.name} | {item.split} | {layout.height}x{layout.width} |" in text
        assert f"| {layout.free_cells} |" in text.split(f"| {item.name} |")[1].split("\n")[0] + "\n"
