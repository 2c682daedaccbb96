"""Publishing the reproduction: the reports of ``make paper``, ``make budget`` and ``make ablation``
copied into ``docs/results/``, and the README's tables filled from the copies.

:func:`publish` copies each sweep's report files (:data:`PAPER_FILES`, :data:`BUDGET_FILES`,
:data:`ABLATION_FILES`) into a staging folder beside ``docs/results`` and swaps it in only when
every copy succeeded, so a failure leaves the old copy whole. A link of ``report.md`` whose target
did not travel (each job's ``best.gif`` stays in its sweep) becomes the text and its path inside
the sweep. Then :func:`fill_blocks` replaces what stands between each README marker pair
``<!-- begin: NAME -->`` and ``<!-- end: NAME -->`` (:data:`BLOCKS`) with the tables of the
published reports, and the README is rewritten atomically: a marker missing or doubled is an
error and the README is left as it was.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
from pathlib import Path

from uavswarm.analysis.sweep import paper_grid, scan
from uavswarm.errors import UavswarmError
from uavswarm.results import ResultsError, read_timing

PAPER_FILES = ("table.csv", "stats.csv", "paper_comparison.csv", "claims.csv", "report.md", "figures")
BUDGET_FILES = ("budget.csv", "budget_agreement.csv", "budget.md")
ABLATION_FILES = ("ablation.csv", "ablation.md")
BLOCKS = ("results-status", "paper-comparison", "claims", "budget", "ablation")
LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")


def publish(paper_dir: Path, budget_dir: Path, ablation_dir: Path, dest: Path, readme: Path) -> list[Path]:
    """Copy the three reports into ``dest`` (``paper/``, ``budget/``, ``ablation/``), then fill
    ``readme``'s blocks from them; the files written.

    Raises:
        UavswarmError: a report file is missing (run ``make results``' report steps first), or a
            README marker is missing or doubled.
    """
    paper_dir, budget_dir, ablation_dir, dest = map(Path, (paper_dir, budget_dir, ablation_dir, dest))
    sources = {"paper": (paper_dir, PAPER_FILES), "budget": (budget_dir, BUDGET_FILES)}
    sources["ablation"] = (ablation_dir, ABLATION_FILES)
    missing = [str(d / f) for d, files in sources.values() for f in files if not (d / f).exists()]
    if missing:
        raise UavswarmError(f"no report to publish: {missing[0]} is missing (run the reports first)")
    text = Path(readme).read_text()
    staging = dest.with_name(f".{dest.name}-new")
    shutil.rmtree(staging, ignore_errors=True)
    try:
        for part, (source, files) in sources.items():
            (staging / part).mkdir(parents=True)
            for name in files:
                if (source / name).is_dir():
                    shutil.copytree(source / name, staging / part / name)
                else:
                    shutil.copy2(source / name, staging / part / name)
        report = staging / "paper" / "report.md"
        report.write_text(_untravelled_links(report.read_text(), paper_dir, staging / "paper"))
        filled = fill_blocks(text, readme_blocks(staging, status_line(paper_dir, budget_dir, ablation_dir)))
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    shutil.rmtree(dest, ignore_errors=True)
    staging.rename(dest)
    tmp = Path(readme).with_name(Path(readme).name + ".tmp")
    tmp.write_text(filled)
    os.replace(tmp, readme)
    return [dest / part for part in sources] + [Path(readme)]


def _untravelled_links(text: str, source: Path, copy: Path) -> str:
    """``[text](target)`` whose relative target is not in ``copy``: ``text (`source/target`)``."""

    def plain(match: re.Match) -> str:
        label, target = match.groups()
        if "://" in target or target.startswith("#") or (copy / target).exists():
            return match.group(0)
        return f"{label} (`{(source / target).as_posix()}`)"

    return LINK.sub(plain, text)


def status_line(paper_dir: Path, budget_dir: Path, ablation_dir: Path) -> str:
    """How complete the three experiments are, and the paper grid's job time, in one paragraph."""
    grid = paper_grid()
    runs = [run for run in scan(paper_dir).runs if run.key in grid]
    done = [key for key in grid if key in {run.key for run in runs}]
    seconds = 0.0
    for run in runs:
        with contextlib.suppress(ResultsError):  # an older run without timing.json: not counted
            seconds += read_timing(run.path)["train_seconds"]
    budget = len(scan(budget_dir).runs)
    ablation = len(scan(ablation_dir).runs)
    return (
        f"As of this commit: the paper grid has {len(done)} of its {len(grid)} jobs ({seconds / 3600:.1f} hours of "
        "job time by their `timing.json`; a resumed job counts only its last process), the budget experiment "
        f"{budget} jobs, the ablation {ablation}."
    )


def _section(text: str, title: str, upto: str = "\n## ") -> str:
    start = text.find(title)
    if start < 0:
        raise UavswarmError(f"the published report has no section {title!r}")
    end = text.find(upto, start + len(title))
    return text[start : end if end >= 0 else len(text)]


def _tables(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if line.startswith("|"))


def readme_blocks(published: Path, status: str) -> dict[str, str]:
    """The README's blocks (:data:`BLOCKS`) from the reports published under ``published``."""
    report = (published / "paper" / "report.md").read_text()
    comparison = _section(report, "## Beside the paper's Table")
    summary = [
        line for line in comparison.splitlines() if line.startswith(("Spearman", "Missing")) or "cells within" in line
    ]
    budget = (published / "budget" / "budget.md").read_text()
    ablation = (published / "ablation" / "ablation.md").read_text()
    variants = [f"*{part.splitlines()[0]}*\n\n{_tables(part)}" for part in ablation.split("\n## ")[1:] if _tables(part)]
    return {
        "results-status": status,
        "paper-comparison": _tables(comparison) + "\n\n" + "\n".join(summary),
        "claims": _tables(_section(report, "## The paper's claims")),
        "budget": _tables(_section(budget, "## Best total actions per budget"))
        + "\n\nAgreement with the paper (over the cells every budget covers; every reading of "
        "`docs/reproduction.md`):\n\n" + _tables(_section(budget, "## Agreement with the paper", "Readings:")),
        "ablation": "\n\n".join(variants),
    }


def fill_blocks(text: str, blocks: dict[str, str]) -> str:
    """``text`` with each block's body between its markers replaced.

    Raises:
        UavswarmError: a block's markers are missing or appear more than once.
    """
    for name, body in blocks.items():
        pattern = re.compile(rf"(<!-- begin: {re.escape(name)} -->\n).*?(<!-- end: {re.escape(name)} -->)", re.S)
        text, count = pattern.subn(lambda m, body=body: m.group(1) + body.strip() + "\n" + m.group(2), text)
        if count != 1:
            raise UavswarmError(
                f"the README has {count} marker pairs '<!-- begin: {name} -->' ... '<!-- end: {name} -->' (want one)"
            )
    return text
