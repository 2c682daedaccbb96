"""Publishing the reports into docs/results and the README's blocks (uavswarm.analysis.publish)."""

from __future__ import annotations

import pytest

from uavswarm.analysis.publish import BLOCKS, fill_blocks, publish
from uavswarm.errors import UavswarmError
from uavswarm.publish import main

REPORT = """# Results

## Beside the paper's Table

Paper: the published Table.

| Map | UAVs | Paper | reproduction |
|---|---|---|---|
| 5x5 | 1 | 189.0 ± 91.1 | 67.4 ± 25.5 |

Spearman's rank correlation of the means over the 1 cells with both: rho = nan.
1 of 1 cells within 20% of the paper's mean.

## The paper's claims

| Claim | Verdict |
|---|---|
| (a) More UAVs need fewer total actions | partly |

## Animations

- 5x5_1uav_local_proposed: [best training episode](5x5_1uav_local_proposed_0/best.gif)
- [a figure](figures/a.png)
"""
BUDGET = """# Budget

## Best total actions per budget (`max_cycles`)

| Map | 100 cycles |
|---|---|
| 5x5 | 50.0 ± 1.0 |

## Agreement with the paper, per budget and reading

| max_cycles | Reading |
|---|---|
| 100 | best |

Readings: best, median.
"""
ABLATION = """# Ablation

## 5x5, 2 UAVs, global, proposed (paper: 86.6 ± 34.6)

| Variant | Best total actions |
|---|---|
| authors | 104.0 ± 23.7 (5/5) |
"""
README = "".join(f"intro\n<!-- begin: {name} -->\nold {name}\n<!-- end: {name} -->\n" for name in BLOCKS)


@pytest.fixture
def sweeps(tmp_path):
    paper, budget, ablation = tmp_path / "paper", tmp_path / "budget", tmp_path / "ablation"
    for d in (paper / "figures", budget, ablation):
        d.mkdir(parents=True)
    (paper / "report.md").write_text(REPORT)
    (paper / "figures" / "a.png").write_bytes(b"png")
    for name in ("table.csv", "stats.csv", "paper_comparison.csv", "claims.csv"):
        (paper / name).write_text(f"{name}\n")
    (budget / "budget.md").write_text(BUDGET)
    for name in ("budget.csv", "budget_agreement.csv"):
        (budget / name).write_text(f"{name}\n")
    (ablation / "ablation.md").write_text(ABLATION)
    (ablation / "ablation.csv").write_text("ablation.csv\n")
    readme = tmp_path / "README.md"
    readme.write_text(README)
    return paper, budget, ablation, tmp_path / "docs" / "results", readme


def test_publish_copies_the_reports_and_fills_every_readme_block(sweeps):
    paper, budget, ablation, dest, readme = sweeps
    publish(paper, budget, ablation, dest, readme)
    assert (dest / "paper" / "figures" / "a.png").read_bytes() == b"png"
    assert (dest / "budget" / "budget_agreement.csv").read_text() == "budget_agreement.csv\n"
    copied = (dest / "paper" / "report.md").read_text()
    # the gif stayed in the sweep: its link becomes its path there; the copied figure keeps its link
    assert f"best training episode (`{(paper / '5x5_1uav_local_proposed_0/best.gif').as_posix()}`)" in copied
    assert "[a figure](figures/a.png)" in copied
    text = readme.read_text()
    assert "old " not in text and text.count("intro\n") == len(BLOCKS)
    assert "| 5x5 | 1 | 189.0 ± 91.1 | 67.4 ± 25.5 |\n\nSpearman's rank" in text
    assert "1 of 1 cells within 20%" in text and "| (a) More UAVs need fewer total actions | partly |" in text
    assert "| 5x5 | 50.0 ± 1.0 |" in text and "| 100 | best |" in text and "Readings:" not in text
    assert "*5x5, 2 UAVs, global, proposed (paper: 86.6 ± 34.6)*\n\n| Variant" in text
    assert "the paper grid has 0 of its 50 jobs (0.0 hours of job time" in text  # no results.json in these sweeps
    publish(paper, budget, ablation, dest, readme)
    assert readme.read_text() == text  # publishing again changes nothing


def test_a_missing_marker_or_report_leaves_the_readme_and_the_old_copy(sweeps):
    paper, budget, ablation, dest, readme = sweeps
    publish(paper, budget, ablation, dest, readme)
    before = readme.read_text()
    readme.write_text(before.replace("<!-- end: claims -->", ""))
    broken = readme.read_text()
    (paper / "report.md").write_text(REPORT.replace("| 5x5 | 1 |", "| 6x6 | 1 |"))
    with pytest.raises(UavswarmError, match="the README has 0 marker pairs"):
        publish(paper, budget, ablation, dest, readme)
    assert readme.read_text() == broken and "| 5x5 | 1 |" in (dest / "paper" / "report.md").read_text()
    assert not (dest.parent / ".results-new").exists()  # no staging copy left behind
    readme.write_text(before)
    (budget / "budget.md").unlink()
    with pytest.raises(UavswarmError, match=r"budget\.md is missing"):
        publish(paper, budget, ablation, dest, readme)
    assert readme.read_text() == before and (dest / "budget" / "budget.md").exists()


def test_fill_blocks_refuses_a_doubled_marker():
    text = README + "<!-- begin: ablation -->\nx\n<!-- end: ablation -->\n"
    with pytest.raises(UavswarmError, match="2 marker pairs '<!-- begin: ablation -->'"):
        fill_blocks(text, {"ablation": "new"})


def test_the_command_line_says_what_is_missing_in_one_line(sweeps, capsys):
    paper, budget, ablation, dest, readme = sweeps
    with pytest.raises(SystemExit) as stop:
        main([str(paper), str(budget), str(ablation / "nowhere"), "--to", str(dest), "--readme", str(readme)])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "ablation.csv is missing" in err
    assert not dest.exists() and readme.read_text() == README
