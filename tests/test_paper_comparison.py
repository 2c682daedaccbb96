"""The paper's published Table beside a sweep, its claims, and the protocol labels, on synthetic sweeps."""

import csv
import math
import statistics
from pathlib import Path

import pytest
from scipy import stats as sps
from test_report import ROOT, report_cli, write_run

from uavswarm.analysis import paper as published
from uavswarm.analysis.report import make_report
from uavswarm.analysis.stats import sign_test, variance_ratio_from_stats, welch_from_stats
from uavswarm.analysis.sweep import JobKey, paper_grid
from uavswarm.analysis.table import Row, SeedRun
from uavswarm.task.maps import load_map

QUICK = "— a smoke test, not the paper's protocol)"


def read_csv(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def welch_by_hand(m1, s1, n1, m2, s2, n2):
    """Welch's t and its two-sided p from the Welch-Satterthwaite degrees of freedom."""
    v1, v2 = s1**2 / n1, s2**2 / n2
    t = (m1 - m2) / math.sqrt(v1 + v2)
    df = (v1 + v2) ** 2 / (v1**2 / (n1 - 1) + v2**2 / (n2 - 1))
    return t, 2 * sps.t.sf(abs(t), df)


def job(root: Path, key, best):
    write_run(root / JobKey(*key).label, key, best)


# ---------------------------------------------------------------- the paper's Table
def test_the_published_table_is_the_papers_grid():
    table = published.read_paper_table()
    assert list(table) == [k for k in table]  # the file's order
    assert set(table) == set(paper_grid())  # one UAV: "baseline" is the report's mode=local
    cell = table[JobKey("5x5", 1, "local", "proposed")]
    assert (cell.mean, cell.std, cell.n) == (189.0, 91.06, 5)
    assert table[JobKey("9x9", 3, "global", "proposed")].mean == 761.0


GOOD = "map,uavs,mode,model,mean,std\n5x5,1,baseline,proposed,189.0,91.06\n"


@pytest.mark.parametrize(
    "text, problem",
    [
        ("", "expected the columns map,uavs,mode,model,mean,std"),
        ("map,uavs,mode,model,mean\n5x5,1,baseline,proposed,1\n", "expected the columns"),
        ("map,uavs,mode,model,mean,std\n", "no rows"),
        (GOOD + "5x5,2,local,proposed,abc,1\n", "line 3: mean 'abc' is not a number"),
        (GOOD + "5x5,2,local,proposed,nan,1\n", "line 3: mean 'nan' must be a finite number"),
        (GOOD + "5x5,2,local,proposed,10,-1\n", "line 3: std '-1' must be a finite number >= 0"),
        (GOOD + "5x5,two,local,proposed,10,1\n", "line 3: uavs 'two' is not an integer"),
        (GOOD + "5x5,1,local,proposed,10,1\n", "line 3: mode 'local' with 1 UAV"),
        (GOOD + "5x5,2,baseline,proposed,10,1\n", "line 3: mode 'baseline' with 2 UAVs"),
        (GOOD + "5x5,1,baseline,proposed,10,1\n", "line 3: 5x5_1uav_local_proposed appears twice"),
        (GOOD + "5x5,2,local,proposed,10\n", "line 3: expected 6 fields"),
        (GOOD + "5x5,2,local,proposed,10,1,7\n", "line 3: expected 6 fields"),
    ],
)
def test_a_malformed_table_is_one_error_line(tmp_path, text, problem):
    path = tmp_path / "paper_table.csv"
    path.write_text(text)
    with pytest.raises(published.PaperTableError) as caught:
        published.read_paper_table(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and problem in message and "\n" not in message


def test_the_report_refuses_a_malformed_table_in_one_line_and_writes_nothing(tmp_path):
    sweep = tmp_path / "sweep"
    job(sweep, ("5x5", 2, "local", "proposed"), [40, 44, 41])
    bad = tmp_path / "bad.csv"
    bad.write_text(GOOD + "5x5,2,local,proposed,10,x\n")
    proc = report_cli(sweep, "--no-figures", "--paper-table", bad)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("error: ") and f"{bad}: line 3: std 'x' is not a number" in line
    assert not (sweep / "report.md").exists() and not (sweep / "paper_comparison.csv").exists()
    missing = report_cli(sweep, "--no-figures", "--paper-table", tmp_path / "none.csv")
    assert missing.returncode == 2 and "cannot read the paper's table" in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1


# ---------------------------------------------------------------- cell by cell
CELLS = {
    ("5x5", 1, "local", "proposed"): [100, 120, 110, 130, 140],  # paper 189.0 ± 91.06
    ("5x5", 2, "local", "proposed"): [40, 44, 41, 50],  # paper 79.4 ± 7.82
    ("5x5", 2, "global", "puente2022"): [140, 150, 160, 170, 155],  # paper 153.8 ± 56.42
    ("6x6", 2, "local", "proposed"): [None, None, None],  # no seed covered the map
    ("6x6", 3, "local", "dqn"): [50, 52, 54],  # not a model of the paper: left out
}


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    root = tmp_path_factory.mktemp("cells") / "paper-quick"
    for key, best in CELLS.items():
        job(root, key, best)
    report = make_report(root, figures=False)
    return root, report


def test_each_cell_has_both_sides_the_ratio_and_welch_from_summary_statistics(compared):
    root, report = compared
    records = read_csv(root / "paper_comparison.csv")
    assert report.files["paper"] == root / "paper_comparison.csv"
    assert len(records) == 50  # every cell of the paper's Table, present or not
    by_key = {(r["map"], int(r["uavs"]), r["mode"], r["model"]): r for r in records}
    paper = published.read_paper_table()
    for key, best in CELLS.items():
        if key[3] == "dqn":
            assert key not in by_key
            continue
        r, p = by_key[key], paper[JobKey(*key)]
        assert r["present"] == "True" and int(r["n_seeds"]) == len(best)
        assert float(r["paper_mean"]) == p.mean and float(r["paper_std"]) == p.std and r["paper_n"] == "5"
        done = [b for b in best if b is not None]
        assert int(r["repro_n"]) == len(done)
        if not done:
            assert r["repro_mean"] == r["ratio"] == r["welch_p"] == "" and "no seed covered" in r["note"]
            continue
        m, s = statistics.mean(done), statistics.stdev(done)
        assert float(r["repro_mean"]) == pytest.approx(m) and float(r["repro_std"]) == pytest.approx(s)
        assert float(r["ratio"]) == pytest.approx(m / p.mean)
        assert r["within_20"] == str(abs(m / p.mean - 1) <= 0.2)
        t, pv = welch_by_hand(m, s, len(done), p.mean, p.std, 5)
        assert float(r["welch_t"]) == pytest.approx(t, rel=1e-9)
        assert float(r["welch_p"]) == pytest.approx(pv, rel=1e-7)
        assert r["significant"] == str(pv < 0.1)
    assert by_key[("5x5", 2, "global", "puente2022")]["within_20"] == "True"
    assert by_key[("7x7", 1, "local", "proposed")]["present"] == "False"


def test_spearman_and_agreement_over_the_cells_present(compared):
    root, _ = compared
    records = read_csv(root / "paper_comparison.csv")
    both = [r for r in records if r["repro_mean"]]
    assert len(both) == 3
    rho = sps.spearmanr([float(r["paper_mean"]) for r in both], [float(r["repro_mean"]) for r in both])
    text = (root / "report.md").read_text()
    section = text.split("## Beside the paper's Table")[1].split("\n## ")[0]
    assert f"over the 3 cells with both: rho = {rho.statistic:.2f} (p = {rho.pvalue:.3g})" in section
    assert "1 of 3 cells within 20% of the paper's mean." in section
    assert "cut by a wall-clock limit" in section and "only data available" in section
    assert "Missing from the sweep (46 of 50 cells): " in section and "9x9_3uav_global_proposed" in section
    row = next(line for line in section.splitlines() if line.startswith("| 5x5 | 2 | global | puente2022 |"))
    assert "| 153.8 ± 56.4 | 155.0 ± 11.2 | 5/5 | 1.01 |" in row
    assert "| 6x6 | 2 | local | proposed | 123.0 ± 13.0 | none covered | 0/3 |" in section
    assert "| 5x5 | 1 | baseline | proposed |" in section
    assert "dqn" not in section


def test_the_quick_sweep_is_labelled_as_such(compared):
    root, _ = compared
    label = "reproduction (paper-quick: 3-5 seeds, 4 episodes, 40 cycles — a smoke test, not the paper's protocol)"
    text = (root / "report.md").read_text()
    assert f"- what this is: {label}" in text
    assert f"| Paper (published) | {label} |" in text and f"| Verdict | {label} | Verdict |" in text
    assert {r["protocol"] for r in read_csv(root / "paper_comparison.csv")} == {label}


def rows_of(seeds: int, episodes: int, max_cycles: int, key=("8x8", 2, "local", "proposed")) -> Row:
    runs = [SeedRun({"seed": s, "best": None, "episodes": [], "eval": {}}) for s in range(seeds)]
    settings = {"episodes": episodes, "max_cycles": max_cycles}
    return Row(JobKey(*key), load_map(key[0], n_uavs=key[1]), settings, seeds=runs)


def test_protocol_labels():
    quick = [rows_of(3, 4, 200), rows_of(3, 4, 200, ("5x5", 1, "local", "puente2022"))]
    assert published.protocol_label(quick, "paper-quick") == (
        "reproduction (paper-quick: 3 seeds, 4 episodes, 200 cycles — a smoke test, not the paper's protocol)"
    )
    assert not published.follows_protocol(quick)
    full = [rows_of(5, 30, 1000), rows_of(5, 30, 1000, ("9x9", 3, "global", "proposed"))]
    assert published.follows_protocol(full)
    assert published.protocol_label(full, "paper") == (
        "reproduction (paper: 5 seeds, 30 episodes, 1000 cycles, the paper's protocol)"
    )
    longer = [rows_of(5, 60, 2000)]
    assert published.protocol_label(longer, "long") == (
        "reproduction (long: 5 seeds, 60 episodes, 2000 cycles — not the paper's protocol)"
    )
    partial = [rows_of(5, 30, 1000), rows_of(2, 30, 1000)]  # a sweep still running: some seeds missing
    assert published.protocol_label(partial, "paper").endswith("2-5 seeds, 30 episodes, 1000 cycles " + QUICK)


# ---------------------------------------------------------------- the claims
# a paper where (a), (b) and (c) hold everywhere and (d) nowhere (global stds below local ones)
CRAFTED_PAPER = """map,uavs,mode,model,mean,std
5x5,1,baseline,puente2022,300,50
5x5,2,local,puente2022,200,50
5x5,2,global,puente2022,210,40
5x5,3,local,puente2022,100,50
5x5,3,global,puente2022,110,40
5x5,1,baseline,proposed,250,50
5x5,2,local,proposed,150,50
5x5,2,global,proposed,160,40
5x5,3,local,proposed,80,50
5x5,3,global,proposed,90,40
"""
# a sweep where each claim holds in a known share of the comparisons
CRAFTED_SWEEP = {
    ("5x5", 1, "local", "proposed"): [100, 101, 102],  # 101
    ("5x5", 2, "local", "proposed"): [60, 61, 62],  # 61, sd 1
    ("5x5", 2, "global", "proposed"): [90, 91, 92],  # 91, sd 1: far from local (c fails), same sd (d fails)
    ("5x5", 3, "local", "proposed"): [40, 41, 42],  # 41, sd 1
    ("5x5", 3, "global", "proposed"): [30, 50, 70],  # 50, sd 20: near local (c holds), larger sd (d holds)
    ("5x5", 1, "local", "puente2022"): [90, 91, 92],  # 91
    ("5x5", 2, "local", "puente2022"): [95, 96, 97],  # 96, sd 1
    ("5x5", 2, "global", "puente2022"): [70, 86, 102],  # 86, sd 16: c holds, d holds
    ("5x5", 3, "local", "puente2022"): [80, 81, 82],  # 81, sd 1
    ("5x5", 3, "global", "puente2022"): [88, 89, 90],  # 89, sd 1: c fails, d fails
}


@pytest.fixture(scope="module")
def crafted(tmp_path_factory):
    base = tmp_path_factory.mktemp("claims")
    table = base / "paper_table.csv"
    table.write_text(CRAFTED_PAPER)
    root = base / "sweep"
    for key, best in CRAFTED_SWEEP.items():
        job(root, key, best)
    report = make_report(root, figures=False, paper_table=table)
    return root, table, report


def test_claims_counts_and_verdicts_on_a_crafted_sweep(crafted):
    root, table, report = crafted
    records = published.claims(published.read_paper_table(table), report.rows)
    assert read_csv(root / "claims.csv") == [{k: str(v) for k, v in r.items()} for r in records]
    counts = {(c, s): 0 for c in "abcd" for s in ("paper", "reproduction")}
    for r in records:
        counts[(r["claim"], r["side"])] += 1
    assert counts == {(c, s): n for c, n in zip("abcd", (8, 5, 4, 4)) for s in ("paper", "reproduction")}
    verdicts = {(v.claim, v.side): v for v in published.claims_summary(records)}
    assert [verdicts[(c, "paper")].verdict for c in "abcd"] == ["holds", "holds", "holds", "does not hold"]
    got = [(verdicts[(c, "reproduction")].holds, verdicts[(c, "reproduction")].compared) for c in "abcd"]
    assert got == [(6, 8), (3, 5), (2, 4), (2, 4)]
    assert [verdicts[(c, "reproduction")].verdict for c in "abcd"] == [
        "partly: 6 of 8",
        "partly: 3 of 5",
        "partly: 2 of 4",
        "partly: 2 of 4",
    ]
    assert verdicts[("a", "paper")].sign.p_value == pytest.approx(1 / 256)  # 8 of 8 by chance
    assert verdicts[("c", "paper")].sign is None
    text = (root / "report.md").read_text()
    section = text.split("## The paper's claims")[1].split("\n## ")[0]
    line = next(x for x in section.splitlines() if x.startswith("| (a) More UAVs need fewer total actions"))
    assert "lower mean on the claimed side in 8 of 8" in line and "| holds |" in line and "| partly: 6 of 8 |" in line
    line = next(x for x in section.splitlines() if x.startswith("| (d)"))
    assert "on the claimed side in 0 of 4" in line and "| does not hold |" in line and "| partly: 2 of 4 |" in line


def test_each_claim_comparison_carries_its_test(crafted):
    root, _, _ = crafted
    records = read_csv(root / "claims.csv")

    def find(claim, side, a, b):
        return next(r for r in records if (r["claim"], r["side"], r["a"], r["b"]) == (claim, side, a, b))

    # (c) on the sweep: Welch's t on the seed values equals scipy's on the same values
    r = find("c", "reproduction", "5x5_3uav_global_proposed", "5x5_3uav_local_proposed")
    ref = sps.ttest_ind([30, 50, 70], [40, 41, 42], equal_var=False)
    assert float(r["statistic"]) == pytest.approx(ref.statistic) and float(r["p_value"]) == pytest.approx(ref.pvalue)
    assert r["holds"] == "True" and r["significant"] == "False"
    r = find("c", "reproduction", "5x5_2uav_global_proposed", "5x5_2uav_local_proposed")
    assert r["holds"] == "False" and r["significant"] == "True"
    # (b) on the paper: Welch from the published mean ± std, n = 5
    r = find("b", "paper", "5x5_2uav_local_puente2022", "5x5_2uav_local_proposed")
    t, p = welch_by_hand(200, 50, 5, 150, 50, 5)
    assert float(r["statistic"]) == pytest.approx(t) and float(r["p_value"]) == pytest.approx(p)
    assert r["significant"] == str(p < 0.1)
    # (d) on the sweep: the F-test of the two variances
    r = find("d", "reproduction", "5x5_2uav_global_puente2022", "5x5_2uav_local_puente2022")
    f = 16.0**2 / 1.0**2
    assert float(r["statistic"]) == pytest.approx(f)
    assert float(r["p_value"]) == pytest.approx(2 * sps.f.sf(f, 2, 2))
    # (a) with one UAV: the baseline against each mode
    assert find("a", "reproduction", "5x5_1uav_local_puente2022", "5x5_2uav_local_puente2022")["holds"] == "False"
    assert find("a", "reproduction", "5x5_1uav_local_puente2022", "5x5_2uav_global_puente2022")["holds"] == "True"


def test_missing_cells_count_as_without_data(tmp_path):
    table = tmp_path / "paper_table.csv"
    table.write_text(CRAFTED_PAPER)
    root = tmp_path / "sweep"
    job(root, ("5x5", 2, "local", "proposed"), [60, 61, 62])
    job(root, ("5x5", 2, "local", "puente2022"), [95, 96, 97])
    report = make_report(root, figures=False, paper_table=table)
    records = published.claims(published.read_paper_table(table), report.rows)
    verdicts = {(v.claim, v.side): v for v in published.claims_summary(records)}
    b = verdicts[("b", "reproduction")]
    assert (b.compared, b.holds, b.without_data, b.verdict) == (1, 1, 4, "holds")
    assert verdicts[("c", "reproduction")].verdict == "no data"
    assert "4 without data" in b.evidence


def test_summary_statistic_tests_match_scipy_and_refuse_what_they_cannot_test():
    res = welch_from_stats(61.0, 1.0, 3, 91.0, 1.0, 3)
    ref = sps.ttest_ind_from_stats(61.0, 1.0, 3, 91.0, 1.0, 3, equal_var=False)
    assert res.statistic == pytest.approx(ref.statistic) and res.p_value == pytest.approx(ref.pvalue)
    assert welch_from_stats(1.0, None, 1, 2.0, 1.0, 5).note.startswith("n/a: needs at least 2 values")
    assert welch_from_stats(1.0, 0.0, 3, 2.0, 0.0, 5).note == "n/a: both standard deviations are zero"
    f = variance_ratio_from_stats(2.0, 5, 1.0, 5)
    assert f.statistic == 4.0 and f.p_value == pytest.approx(2 * sps.f.sf(4.0, 4, 4))
    assert variance_ratio_from_stats(0.5, 5, 1.0, 5).p_value == pytest.approx(2 * sps.f.cdf(0.25, 4, 4))
    assert sign_test(3, 5).p_value == pytest.approx(sps.binomtest(3, 5, 0.5, alternative="greater").pvalue)
    assert sign_test(0, 0).p_value is None


def test_a_sweep_of_other_models_has_no_paper_section(tmp_path):
    job(tmp_path, ("5x5", 2, "local", "dqn"), [40, 44, 41])
    report = make_report(tmp_path, figures=False)
    assert "paper" not in report.files and not (tmp_path / "paper_comparison.csv").exists()
    assert "## Beside the paper's Table" not in (tmp_path / "report.md").read_text()


def test_the_published_table_is_found_from_the_package():
    assert published.PAPER_TABLE == ROOT / "docs" / "paper_table.csv"


def test_the_rank_correlation_within_each_map_is_spearman_over_its_configurations():
    from uavswarm.analysis.paper import within_maps

    def record(m, paper, repro):
        return {"map": m, "paper_mean": paper, "repro_mean": repro, "within_20": False}

    records = [record("5x5", p, r) for p, r in ((1, 4), (2, 3), (3, 2), (4, 1.5))]
    records += [record("6x6", p, r) for p, r in ((10, 10), (20, 30), (30, 25), (40, 50))]
    records += [record("7x7", 5, 6), record("7x7", 6, ""), record("8x8", 1, "")]
    found = dict(within_maps(records))
    assert list(found) == ["5x5", "6x6", "7x7"]  # 8x8: no reproduction mean
    for name in ("5x5", "6x6"):
        mine = [r for r in records if r["map"] == name]
        rho = sps.spearmanr([r["paper_mean"] for r in mine], [r["repro_mean"] for r in mine])
        assert found[name].statistic == pytest.approx(rho.statistic)
        assert found[name].p_value == pytest.approx(rho.pvalue)
    assert found["5x5"].statistic == pytest.approx(-1.0)  # the reverse order
    assert found["7x7"].p_value is None and "at least 3 pairs" in found["7x7"].note
