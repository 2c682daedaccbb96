"""The DQN against the optimum and the paper's system (``python -m uavswarm.compare``).

Reads the ``model=dqn`` runs and the planners' ``plan.json`` files under ``DQN_DIR`` (a
``make dqn-table`` sweep) and, with ``--paper``, the proposed system's runs of a paper sweep,
and writes ``comparison.csv`` and ``comparison.md`` into ``DQN_DIR``: per map, swarm size and
mode the proven optimum, the paper's published Table for the proposed system
(``docs/paper_table.csv``: mean ± std of the best total actions over 5 seeds), the reproduced
paper system (best training episode and greedy policy, means over seeds; its columns are labelled
with that sweep's protocol, :func:`uavswarm.analysis.paper.protocol_label`, so that a quick sweep
is never taken for the paper), the DQN's greedy policy (mean over the seeds that cover, and how many do), its
ratio to the optimum (only when every seed covers) and the DQN's training time.

Only validated files count: a ``results.json`` or ``plan.json`` that fails its check is skipped
and a ``timing.json`` that is missing, truncated or bad (or counts only since a resume) leaves
that configuration's training time unknown; each is listed under "Notes" in ``comparison.md``.
Both files are written all or none (:func:`uavswarm.analysis.writers.staged_outputs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from uavswarm.analysis import paper as published
from uavswarm.analysis.sweep import JobKey, scan
from uavswarm.analysis.table import Row, build_rows, planner_yardsticks
from uavswarm.analysis.writers import fixed, md_table, plus_minus, staged_outputs, write_csv
from uavswarm.errors import UavswarmError
from uavswarm.results import TIMING_FILE, ResultsError, mean_std, read_timing

COLUMNS = ["map", "uavs", "mode", "optimum", "published_mean", "published_std", "paper_protocol", "paper_best",
           "paper_greedy", "paper_greedy_covered", "dqn_greedy_mean", "dqn_greedy_std", "dqn_covered", "seeds",
           "ratio", "within_1_25", "train_seconds"]  # fmt: skip
TARGET = 1.25


def _seconds(row: Row, seeds_in: dict[Path, int], notes: list[str]) -> float | None:
    """The training time of ``row``: the sum over its run directories of their ``timing.json``;
    None when any one is unknown (missing, unreadable, bad, resumed, or for other seeds), with a
    note for each such file."""
    total: float | None = 0.0
    for d in row.dirs:
        path = d / TIMING_FILE
        if not path.exists():
            notes.append(f"{path}: missing; the training time of {row.key.label} is unknown")
            total = None
            continue
        try:
            timing = read_timing(path)
        except ResultsError as error:
            notes.append(f"{error}; the training time of {row.key.label} is unknown")
            total = None
            continue
        problem = None
        if timing["resumed"]:
            problem = f"the run was resumed: its {timing['train_seconds']:.0f} s count only since the resume"
        elif timing["seeds"] != seeds_in.get(d):
            problem = f"it times {timing['seeds']} seed(s) but results.json holds {seeds_in.get(d)}"
        if problem:
            notes.append(f"{path}: {problem}; the training time of {row.key.label} is unknown")
            total = None
        elif total is not None:
            total += timing["train_seconds"]
    return total


def _mode(key) -> str:
    """One UAV: local and global are the same system."""
    return key.mode if key.uavs > 1 else "any"


@dataclass
class Comparison:
    """The comparison's records (columns :data:`COLUMNS`) and its notes: the files skipped or
    not trusted, and why."""

    records: list[dict]
    notes: list[str] = field(default_factory=list)
    label: str | None = None  # what the reproduced paper system's columns are (None: no --paper)


def _published(paper_table: Path | None, notes: list[str]) -> dict:
    """The paper's Table by the report's key; empty, with a note, when the default file is absent."""
    if paper_table is None:
        if not published.PAPER_TABLE.is_file():
            notes.append(f"{published.PAPER_TABLE} not found: no published column")
            return {}
        paper_table = published.PAPER_TABLE
    return published.read_paper_table(paper_table)


def compare(dqn_dir: Path, paper_dir: Path | None = None, paper_table: Path | None = None) -> Comparison:
    """One record per DQN configuration (None where unknown), and the notes.

    Raises:
        UavswarmError: ``dqn_dir`` holds no valid finished ``model=dqn`` run, or the paper's
            table (``paper_table``, default ``docs/paper_table.csv``) is malformed.
    """
    found = scan(dqn_dir)
    if not found.runs:
        raise UavswarmError(f"{dqn_dir}: no finished model=dqn runs: {found.why_no_runs()}")
    rows = [r for r in build_rows(found.runs) if r.key.model == "dqn"]
    if not rows:
        raise UavswarmError(f"{dqn_dir}: no finished model=dqn runs")
    notes = [f"{path}: skipped: {why}" for path, why in found.skipped]
    seeds_in = {run.path: len(run.results["runs"]) for run in found.runs}
    paper_rows: dict[tuple, Row] = {}
    plans = dict(found.plans)
    label = None
    table = _published(None if paper_table is None else Path(paper_table), notes)
    if paper_dir is not None:
        paper = scan(paper_dir)
        notes += [f"{path}: skipped: {why}" for path, why in paper.skipped]
        plans.update(paper.plans)
        for r in build_rows(paper.runs):
            if r.key.model == published.PROPOSED:
                paper_rows[(r.key.map, r.key.uavs, _mode(r.key))] = r
        label = published.protocol_label(list(paper_rows.values()), Path(paper_dir).resolve().name)
    yardsticks, planner_notes = planner_yardsticks(plans, rows)
    notes += planner_notes
    records = []
    for row in rows:
        k = row.key
        y = yardsticks.get((k.map, k.uavs))
        optimum = y.optimum if y else None
        greedy = mean_std(row.eval_values)
        covered, seeds = len(row.eval_values), len(row.seeds)
        paper = paper_rows.get((k.map, k.uavs, _mode(k)))
        # one UAV: the paper's baseline, which the report's key names local
        cell = table.get(JobKey(k.map, k.uavs, "local" if k.uavs == 1 else k.mode, published.PROPOSED))
        ratio = greedy["mean"] / optimum if optimum and covered == seeds and covered else None
        records.append(
            {
                "map": k.map,
                "uavs": k.uavs,
                "mode": _mode(k),
                "optimum": optimum,
                "published_mean": cell.mean if cell else None,
                "published_std": cell.std if cell else None,
                "paper_protocol": label if paper else None,
                "paper_best": mean_std(paper.best_values)["mean"] if paper and paper.best_values else None,
                "paper_greedy": mean_std(paper.eval_values)["mean"] if paper and paper.eval_values else None,
                "paper_greedy_covered": f"{len(paper.eval_values)}/{len(paper.seeds)}" if paper else None,
                "dqn_greedy_mean": greedy["mean"] if covered else None,
                "dqn_greedy_std": greedy["std"] if covered > 1 else None,
                "dqn_covered": covered,
                "seeds": seeds,
                "ratio": ratio,
                "within_1_25": ratio is not None and ratio <= TARGET,
                "train_seconds": _seconds(row, seeds_in, notes),
            }
        )
    return Comparison(records, notes, label)


def comparison_records(dqn_dir: Path, paper_dir: Path | None = None, paper_table: Path | None = None) -> list[dict]:
    """One record per DQN configuration (columns :data:`COLUMNS`, None where unknown)."""
    return compare(dqn_dir, paper_dir, paper_table).records


def _cell(value: float | None, digits: int = 1) -> str:
    # a count (the optimum) prints as it is; means, ratios and seconds get fixed decimals
    return str(value) if isinstance(value, int) else fixed(value, digits, missing="-")


def comparison_markdown(records: list[dict], notes: list[str] | tuple[str, ...] = (), label: str | None = None) -> str:
    """The README's table: one line per configuration; then the notes, if any.

    ``label`` names the reproduced paper system's runs (:func:`uavswarm.analysis.paper.protocol_label`);
    without it their columns say "reproduction"."""
    repro = label or "reproduction"
    header = ["map", "UAVs", "mode", "optimum", "paper's Table (published)", f"{repro}: best", f"{repro}: greedy",
              "DQN greedy", "covering seeds", "ratio", "within 1.25", "training (s)"]  # fmt: skip
    body = []
    for r in records:
        paper_greedy = _cell(r["paper_greedy"])
        if r["paper_greedy_covered"]:
            paper_greedy += f" ({r['paper_greedy_covered']})"
        body.append(
            [
                r["map"],
                str(r["uavs"]),
                r["mode"],
                _cell(r["optimum"]),
                plus_minus(r["published_mean"], r["published_std"], missing="-"),
                _cell(r["paper_best"]),
                paper_greedy,
                plus_minus(r["dqn_greedy_mean"], r["dqn_greedy_std"], missing="-"),
                f"{r['dqn_covered']}/{r['seeds']}",
                _cell(r["ratio"], 2),
                "yes" if r["within_1_25"] else "no",
                _cell(r["train_seconds"], 0),
            ]
        )
    met = sum(r["within_1_25"] for r in records)
    summary = f"{met} of {len(records)} configurations within {TARGET} times the optimum on every seed."
    lines = [*md_table(header, body), "", summary]
    lines += [
        "",
        "paper's Table (published): the proposed system's mean ± std of the best total actions over 5 seeds "
        "(docs/paper_table.csv; the paper's runs were cut by a wall-clock limit).",
    ]
    if notes:
        lines += ["", "Notes:", "", *(f"- {n}" for n in notes)]
    return "\n".join(lines) + "\n"


def write_comparison(
    dqn_dir: str | Path, paper_dir: str | Path | None = None, paper_table: str | Path | None = None
) -> str:
    """Write ``comparison.csv`` and ``comparison.md`` into ``dqn_dir``; return the Markdown.

    Both or neither: they are staged inside ``dqn_dir`` and moved into place together, so an
    error leaves the previous ones untouched. Raises :class:`UavswarmError` when a directory does
    not exist or ``dqn_dir`` holds no valid finished ``model=dqn`` run.
    """
    dqn_dir = Path(dqn_dir)
    paper_dir = None if paper_dir is None else Path(paper_dir)
    for d in (dqn_dir, paper_dir):
        if d is not None and not d.is_dir():
            raise UavswarmError(f"{d}: no such directory")
    result = compare(dqn_dir, paper_dir, None if paper_table is None else Path(paper_table))
    text = comparison_markdown(result.records, result.notes, result.label)
    with staged_outputs(dqn_dir, ("comparison.csv", "comparison.md")) as staging:
        write_csv(staging / "comparison.csv", COLUMNS, result.records)
        (staging / "comparison.md").write_text(text)
    return text
