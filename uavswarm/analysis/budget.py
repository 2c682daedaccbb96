"""Why the reproduction differs from the paper's Table: the flight budget and the reading of the result.

The paper's runs were cut by 30 minutes of wall-clock computation per episode, this project's by
``max_cycles``; and "the total actions of the best episode" can be read in more than one way. The
budget experiment (``make budget``, ``conf/sweep/budget.yaml``) trains the paper's grid on 5x5
and 6x6 with ``max_cycles`` 100, 200 and 400, beside the paper sweep's 1000. This module puts
every budget and every reading beside the paper's Table:

- :data:`READINGS`: ways to turn one seed's 30 training episodes into one number (the paper's
  "best": the fewest total actions among the covering episodes; the mean, median, first and
  last covering episode; the fewest cycles, as if a swarm's move counted once);
- :func:`budget_records`: per budget, reading and cell of the paper's Table, the reproduction's
  mean ± std and n, the ratio to the paper's mean and Welch's test from summary statistics
  (``budget.csv``);
- :func:`agreement_records`: per budget and reading, how the reproduction follows the paper over
  the cells (Spearman's rank correlation, cells within 20%, the median ratio, the cells that
  differ significantly) (``budget_agreement.csv``);
- :func:`write_budget_report`: both files and ``budget.md`` into the experiment's directory, all
  or none.

Runs are grouped by their ``max_cycles`` first, so one directory may hold several budgets of a
configuration; within one budget they pool as in the report (:func:`uavswarm.analysis.table.build_rows`).
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from uavswarm.analysis.paper import AGREE, PAPER_N, Summary, read_paper_table
from uavswarm.analysis.paper import PAPER_TABLE as DEFAULT_PAPER_TABLE
from uavswarm.analysis.stats import ALPHA, spearman, welch_from_stats
from uavswarm.analysis.sweep import JobKey, Run, scan, sort_key
from uavswarm.analysis.table import Row, build_rows
from uavswarm.analysis.writers import csv_cell, fixed, from_csv_cell, md_table, plus_minus, staged_outputs, write_csv
from uavswarm.errors import UavswarmError


def _covered(episodes: Sequence[dict]) -> list[dict]:
    return [e for e in episodes if e["covered"]]


def _totals(episodes: list[dict]) -> list[int]:
    return [int(e["total_actions"]) for e in episodes]


def _best(episodes: list[dict]) -> float | None:
    return min(_totals(episodes)) if episodes else None


def _median(episodes: list[dict]) -> float | None:
    return statistics.median(_totals(episodes)) if episodes else None


def _mean(episodes: list[dict]) -> float | None:
    return statistics.fmean(_totals(episodes)) if episodes else None


def _first(episodes: list[dict]) -> float | None:
    return int(episodes[0]["total_actions"]) if episodes else None


def _last(episodes: list[dict]) -> float | None:
    return int(episodes[-1]["total_actions"]) if episodes else None


def _cycles(episodes: list[dict]) -> float | None:
    return min(int(e["cycles"]) for e in episodes) if episodes else None


# One seed's figure from its covering training episodes, in order; None when none covered the map.
READINGS: dict[str, Callable[[list[dict]], float | None]] = {
    "best": _best,
    "median": _median,
    "mean": _mean,
    "first": _first,
    "last": _last,
    "cycles": _cycles,
}
READING_TEXT = {
    "best": "fewest total actions of a covering episode (the paper's reading)",
    "median": "median total actions of the covering episodes",
    "mean": "mean total actions of the covering episodes",
    "first": "total actions of the first covering episode",
    "last": "total actions of the last covering episode",
    "cycles": "fewest cycles of a covering episode (as if the count were of lock-step cycles, one per swarm move)",
}


def seed_value(episodes: Sequence[dict], reading: str) -> float | None:
    """One seed's figure under ``reading`` (a key of :data:`READINGS`)."""
    return READINGS[reading](_covered(episodes))


def rows_by_budget(runs: Sequence[Run]) -> dict[int, list[Row]]:
    """The runs' rows per ``max_cycles``, in increasing budget."""
    groups: dict[int, list[Run]] = {}
    for run in runs:
        groups.setdefault(int(run.results["config"]["max_cycles"]), []).append(run)
    return {budget: build_rows(groups[budget]) for budget in sorted(groups)}


BUDGET_COLUMNS = ["max_cycles", "reading", "map", "uavs", "mode", "model", "paper_mean", "paper_std", "mean", "std",
                  "n", "n_seeds", "ratio", "within_20", "welch_t", "welch_p", "significant"]  # fmt: skip


def budget_records(budgets: Mapping[int, Sequence[Row]], paper: Mapping[JobKey, Summary]) -> list[dict]:
    """Per budget, reading and cell of the paper's Table that the runs hold (columns :data:`BUDGET_COLUMNS`)."""
    records = []
    for budget, rows in budgets.items():
        index = {r.key: r for r in rows}
        for reading in READINGS:
            for key in sorted(set(paper) & set(index), key=sort_key):
                row, p = index[key], paper[key]
                values = [v for v in (seed_value(s.episodes, reading) for s in row.seeds) if v is not None]
                ours = Summary.of(values)
                ratio = ours.mean / p.mean if ours.mean is not None and p.mean else None
                test = (
                    welch_from_stats(ours.mean, ours.std, ours.n, p.mean, p.std, p.n) if ours.mean is not None else None
                )
                records.append(
                    {
                        "max_cycles": budget,
                        "reading": reading,
                        **key._asdict(),
                        "paper_mean": p.mean,
                        "paper_std": p.std,
                        "mean": csv_cell(ours.mean),
                        "std": csv_cell(ours.std),
                        "n": ours.n,
                        "n_seeds": len(row.seeds),
                        "ratio": csv_cell(ratio),
                        "within_20": "" if ratio is None else abs(ratio - 1) <= AGREE,
                        "welch_t": csv_cell(test and test.statistic),
                        "welch_p": csv_cell(test and test.p_value),
                        "significant": csv_cell(test and test.significant(ALPHA)),
                    }
                )
    return records


AGREEMENT_COLUMNS = ["max_cycles", "reading", "cells", "with_data", "within_20", "spearman_rho", "spearman_p",
                     "median_ratio", "significant"]  # fmt: skip


def _cell(record: dict) -> tuple:
    return record["map"], record["uavs"], record["mode"], record["model"]


MIN_RANK_PAIRS = 5  # fewer pairs give Spearman's rho no p-value worth printing


def agreement_records(records: Sequence[dict]) -> list[dict]:
    """Per budget and reading, over the same cells for every budget: those that every budget holds
    (``cells``) and, of them, those with a mean at every budget under this reading (``with_data``;
    a cell no seed covered at some budget drops out at all of them, so no budget looks better by
    failing): Spearman's rho against the paper's means (its p from :data:`MIN_RANK_PAIRS` pairs
    on), the cells within 20%, the median ratio, and the cells whose Welch test is significant."""
    budgets = {r["max_cycles"] for r in records}
    held = set.intersection(*({_cell(r) for r in records if r["max_cycles"] == b} for b in budgets))
    out = []
    for budget, reading in dict.fromkeys((r["max_cycles"], r["reading"]) for r in records):
        mine = [r for r in records if r["reading"] == reading and _cell(r) in held]
        covered = {c for c in held if all(r["mean"] != "" for r in mine if _cell(r) == c)}
        both = [r for r in mine if r["max_cycles"] == budget and _cell(r) in covered]
        rank = spearman([r["paper_mean"] for r in both], [r["mean"] for r in both])
        out.append(
            {
                "max_cycles": budget,
                "reading": reading,
                "cells": len(held),
                "with_data": len(both),
                "within_20": sum(r["within_20"] is True for r in both),
                "spearman_rho": csv_cell(rank.statistic),
                "spearman_p": csv_cell(rank.p_value) if len(both) >= MIN_RANK_PAIRS else "",
                "median_ratio": statistics.median(r["ratio"] for r in both) if both else "",
                "significant": sum(r["significant"] is True for r in both),
            }
        )
    return out


def _rho(rho, p) -> str:
    if rho == "":
        return "–"
    return f"{rho:.2f}" + ("" if p == "" else f" (p {p:.2g})")


def budget_markdown(records: Sequence[dict], agreement: Sequence[dict], sources: Sequence[Path]) -> str:
    """``budget.md``: the best total actions per cell and budget beside the paper's, then the agreement
    of every budget and reading."""
    budgets = sorted({r["max_cycles"] for r in records})
    best = {(r["max_cycles"], *_cell(r)): r for r in records if r["reading"] == "best"}
    cells = list(dict.fromkeys(_cell(r) for r in records))
    lines = [
        "# The flight budget and the reading of the result, beside the paper's Table",
        "",
        f"Runs: {', '.join(f'`{s}`' for s in sources)}. Each cell: mean ± std over the seeds that covered the "
        f"map (n of the seeds in brackets), then × the paper's mean. Paper: its published Table, n = {PAPER_N}, "
        "runs cut by 30 minutes of wall-clock computation per episode.",
        "",
        "## Best total actions per budget (`max_cycles`)",
        "",
    ]
    body = []
    for cell in cells:
        first = next(r for r in records if _cell(r) == cell)
        row = [cell[0], str(cell[1]), "baseline" if cell[1] == 1 else cell[2], cell[3],
               plus_minus(first["paper_mean"], first["paper_std"])]  # fmt: skip
        for b in budgets:
            r = best.get((b, *cell))
            if r is None:
                row.append("not run")
            elif r["mean"] == "":
                row.append(f"none covered (0/{r['n_seeds']})")
            else:
                best_text = plus_minus(r["mean"], from_csv_cell(r["std"]))
                row.append(f"{best_text} ({r['n']}/{r['n_seeds']}) ×{fixed(from_csv_cell(r['ratio']), 2)}")
        body.append(row)
    lines += md_table(["Map", "UAVs", "Mode", "Model", "Paper"] + [f"{b} cycles" for b in budgets], body)
    lines += [
        "",
        "## Agreement with the paper, per budget and reading",
        "",
        "Over the same cells for every budget (those every budget holds and, for the reading, covers at every "
        f"budget): Spearman's rank correlation with the paper's means (p from {MIN_RANK_PAIRS} cells on), "
        f"the cells within {AGREE:.0%} of the paper's mean, the median ratio reproduction / paper, and the "
        f"cells whose Welch test (from summary statistics, alpha {ALPHA}) says they differ from the paper.",
        "",
    ]
    body = [
        [
            str(a["max_cycles"]),
            a["reading"],
            f"{a['with_data']}/{a['cells']}",
            f"{a['within_20']}/{a['with_data']}",
            _rho(a["spearman_rho"], a["spearman_p"]),
            fixed(from_csv_cell(a["median_ratio"]), 2),
            f"{a['significant']}/{a['with_data']}",
        ]
        for a in agreement
    ]
    lines += md_table(["max_cycles", "Reading", "Cells with data", "Within 20%", "Spearman rho",
                       "Median × paper", "Differ (Welch)"], body)  # fmt: skip
    lines += ["", "Readings:"] + [f"- `{name}`: {text}." for name, text in READING_TEXT.items()]
    return "\n".join(lines) + "\n"


OUTPUTS = ("budget.csv", "budget_agreement.csv", "budget.md")


@dataclass
class BudgetReport:
    """What :func:`write_budget_report` wrote."""

    directory: Path
    budgets: list[int]
    cells: int
    files: list[Path]


def write_budget_report(
    directory: str | Path, others: Sequence[str | Path] = (), paper_table: str | Path | None = None
) -> BudgetReport:
    """Write ``budget.csv``, ``budget_agreement.csv`` and ``budget.md`` into ``directory``, from its runs
    and, for the same configurations, those under ``others`` (e.g. the paper sweep, for its 1000
    cycles). All or none.

    Raises :class:`UavswarmError` when a directory is missing, no run matches a cell of the paper's
    Table, two runs of one configuration and budget differ, or the paper's table is malformed.
    """
    directory = Path(directory)
    sources = [directory, *map(Path, others)]
    for source in sources:
        if not source.is_dir():
            raise UavswarmError(f"directory not found: {source}")
    runs: list[Run] = scan(directory).runs
    keys = {run.key for run in runs}  # the others lend their budgets of the experiment's cells only
    runs += [run for source in sources[1:] for run in scan(source).runs if run.key in keys]
    paper = read_paper_table(DEFAULT_PAPER_TABLE if paper_table is None else paper_table)
    records = budget_records(rows_by_budget(runs), paper)
    if not records:
        raise UavswarmError(f"no finished run of a cell of the paper's Table in {', '.join(map(str, sources))}")
    agreement = agreement_records(records)
    with staged_outputs(directory, OUTPUTS) as staging:
        write_csv(staging / "budget.csv", BUDGET_COLUMNS, records)
        write_csv(staging / "budget_agreement.csv", AGREEMENT_COLUMNS, agreement)
        (staging / "budget.md").write_text(budget_markdown(records, agreement, sources))
    budgets = sorted({r["max_cycles"] for r in records})
    cells = len({_cell(r) for r in records})
    return BudgetReport(directory, budgets, cells, [directory / name for name in OUTPUTS])
