"""The paper's results table, statistics and figures of a sweep directory (``python -m uavswarm.report``).

Reads every ``results.json`` under ``SWEEP_DIR`` (a ``make paper`` sweep, a partial one, or any
tree of ``uavswarm.train`` runs) and the ``plan.json`` files of classical planners found there,
and writes into ``SWEEP_DIR``:

- ``table.csv``: one row per (map, UAVs, mode, model): best and greedy total actions over seeds
  (mean, sample standard deviation, how many seeds count), the planners' optimum and best plan,
  the ratios to the optimum;
- ``stats.csv``: Shapiro-Wilk per distribution, Kruskal-Wallis per map and swarm size across
  configurations, Tukey's HSD per pair (alpha 0.1), for the best and the greedy total actions;
- ``paper_comparison.csv``: each cell of the paper's published Table (``docs/paper_table.csv``)
  beside the sweep's: both means ± stds, the ratio, Welch's t-test from summary statistics
  (:mod:`uavswarm.analysis.paper`);
- ``claims.csv``: every comparison behind the paper's four claims, in its numbers and the sweep's;
- ``report.md``: the tables in the paper's layout, the statistics, the comparison with the paper's
  Table and its claims (labelled with the sweep's protocol), the missing jobs, the figures;
- ``figures/``: box plots, learning curves and best paths (PNG).

Only validated files count (:func:`uavswarm.analysis.sweep.scan`); the others are listed in
``report.md`` with the reason. The outputs are written all or none: into a staging folder inside
``SWEEP_DIR`` first, then moved into place, so that a failure leaves the previous report whole.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from uavswarm.analysis import paper as published
from uavswarm.analysis.markdown import markdown
from uavswarm.analysis.stats import ALPHA, TestResult, kruskal_wallis, shapiro_wilk, tukey_hsd
from uavswarm.analysis.sweep import PAPER_MODELS, JobKey, paper_grid, scan
from uavswarm.analysis.table import (
    METRICS,
    TABLE_COLUMNS,
    Row,
    build_rows,
    config_label,
    metric_values,
    planner_yardsticks,
    table_records,
)
from uavswarm.analysis.writers import staged_outputs, write_csv
from uavswarm.errors import UavswarmError

STATS_COLUMNS = [
    "metric",
    "test",
    "map",
    "uavs",
    "group",
    "other",
    "n",
    "n_other",
    "statistic",
    "p_value",
    "significant",
    "note",
]


@dataclass
class Report:
    """What one call of :func:`make_report` wrote and found."""

    directory: Path
    rows: list[Row]
    files: dict[str, Path] = field(default_factory=dict)
    missing: list[JobKey] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    skipped: list[tuple[Path, str]] = field(default_factory=list)  # files not trusted: (path, why)


# ---------------------------------------------------------------------------- statistics
def _record(metric: str, test: str, key: tuple[str, int], result: TestResult, **extra) -> dict:
    significant = result.significant(ALPHA)
    return {
        "metric": metric,
        "test": test,
        "map": key[0],
        "uavs": key[1],
        "group": extra.get("group", ""),
        "other": extra.get("other", ""),
        "n": extra.get("n", ""),
        "n_other": extra.get("n_other", ""),
        "statistic": "" if result.statistic is None else result.statistic,
        "p_value": "" if result.p_value is None else result.p_value,
        "significant": "" if significant is None else significant,
        "note": result.note,
    }


def statistics_records(rows: Sequence[Row]) -> list[dict]:
    """The rows of ``stats.csv``: every test of the paper for each metric, map and swarm size."""
    records = []
    cells = list(dict.fromkeys((r.key.map, r.key.uavs) for r in rows))
    for metric in METRICS:
        for cell in cells:
            groups = {config_label(r.key): metric_values(r, metric) for r in rows if (r.key.map, r.key.uavs) == cell}
            for name, values in groups.items():
                records.append(_record(metric, "shapiro", cell, shapiro_wilk(values), group=name, n=len(values)))
            if len(groups) < 2:
                continue  # one configuration: nothing to compare
            present = [n for n, v in groups.items() if v]
            kw = kruskal_wallis(groups)
            records.append(
                _record(metric, "kruskal", cell, kw, group="; ".join(present), n=sum(len(v) for v in groups.values()))
            )
            for (a, b), res in tukey_hsd(groups).items():
                records.append(
                    _record(metric, "tukey", cell, res, group=a, other=b, n=len(groups[a]), n_other=len(groups[b]))
                )
    return records


# ---------------------------------------------------------------------------- the report
def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


OUTPUTS = ("table.csv", "stats.csv", "paper_comparison.csv", "claims.csv", "report.md", "figures")


def _paper_lines(rows: list[Row], paper_table: Path | None, name: str, notes: list[str]) -> tuple[list[str], dict]:
    """The report's sections on the paper's Table and claims, and the CSV records behind them."""
    ours = [r for r in rows if r.key.model in PAPER_MODELS]
    label = published.protocol_label(ours or rows, name)
    if paper_table is None:
        if not published.PAPER_TABLE.is_file():
            notes.append(f"{published.PAPER_TABLE} not found: no comparison with the paper's Table")
            return [], {"label": label}
        paper_table = published.PAPER_TABLE
    table = published.read_paper_table(paper_table)
    if not ours:
        return [], {"label": label}  # a sweep of other models: nothing to put beside the paper's
    comparison = published.paper_comparison(ours, table, label)
    claims = published.claims(table, ours)
    lines = published.comparison_section(comparison, label) + published.claims_section(claims, label)
    return lines, {"label": label, "comparison": comparison, "claims": claims}


def make_report(directory: str | Path, figures: bool = True, paper_table: str | Path | None = None) -> Report:
    """Write ``table.csv``, ``stats.csv``, ``paper_comparison.csv``, ``claims.csv``, ``report.md``
    and ``figures/`` into ``directory``.

    ``paper_table`` is the paper's published Table (default ``docs/paper_table.csv``; when that
    default is absent the comparison is left out with a note). All or none: the outputs are
    written into a staging folder inside ``directory`` and moved into place only once every one
    is complete, so an error leaves the previous outputs untouched.

    Raises :class:`UavswarmError` when the directory does not exist, holds no valid finished run,
    or the paper's table is malformed.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise UavswarmError(f"sweep directory not found: {directory}")
    found = scan(directory)
    if not found.runs:
        raise UavswarmError(
            f"no finished runs in {directory}: {found.why_no_runs()}; "
            "run `make paper` or `python -m uavswarm.train -m ...` first"
        )
    rows = build_rows(found.runs)
    yardsticks, notes = planner_yardsticks(found.plans, rows)
    report = Report(directory, rows, notes=notes, skipped=list(found.skipped))
    present = {r.key for r in rows}
    report.missing = [k for k in paper_grid() if k not in present]
    if not set(PAPER_MODELS) & {r.key.model for r in rows}:
        report.missing = []  # a sweep of other models: the paper's grid is not what it set out to run
    paper_lines, paper = _paper_lines(
        rows, None if paper_table is None else Path(paper_table), directory.resolve().name, report.notes
    )
    with staged_outputs(directory, OUTPUTS) as staging:
        write_csv(staging / "table.csv", TABLE_COLUMNS, table_records(rows, yardsticks, directory))
        stats = statistics_records(rows)
        write_csv(staging / "stats.csv", STATS_COLUMNS, stats)
        if "comparison" in paper:
            write_csv(staging / "paper_comparison.csv", published.COMPARISON_COLUMNS, paper["comparison"])
            write_csv(staging / "claims.csv", published.CLAIM_COLUMNS, paper["claims"])
        drawn = _figures(staging / "figures", rows, yardsticks) if figures else {}
        # the figures' paths once in place: report.md links them relative to the sweep directory
        pictures = {caption: directory / "figures" / path.name for caption, path in drawn.items()}
        text = markdown(
            directory, rows, found, yardsticks, stats, pictures, report.missing, report.notes,
            protocol=paper["label"], paper=paper_lines,
        )  # fmt: skip
        (staging / "report.md").write_text(text)
    report.files.update({"table": directory / "table.csv", "stats": directory / "stats.csv"})
    if "comparison" in paper:
        report.files.update({"paper": directory / "paper_comparison.csv", "claims": directory / "claims.csv"})
    report.files.update({f"figure:{caption}": path for caption, path in pictures.items()})
    report.files["report"] = directory / "report.md"
    return report


def _figures(out_dir: Path, rows: list[Row], yardsticks: dict) -> dict[str, Path]:
    from uavswarm.analysis import figures  # matplotlib loads only when figures are drawn

    out_dir.mkdir()
    files = {"best total actions": figures.box_plots(rows, yardsticks, out_dir / "best_total_actions.png")}
    for m in dict.fromkeys(r.key.map for r in rows):
        group = [r for r in rows if r.key.map == m]
        files[f"learning curves {m}"] = figures.learning_curves(group, yardsticks, out_dir / f"curves_{_safe(m)}.png")
        for uavs in dict.fromkeys(r.key.uavs for r in group):
            same = [r for r in group if r.key.uavs == uavs]
            files[f"best paths {m} {uavs} UAV"] = figures.best_paths(
                same, yardsticks.get((m, uavs)), out_dir / f"paths_{_safe(m)}_{uavs}uav.png"
            )
    return files
