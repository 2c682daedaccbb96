"""Why the reproduction differs from the paper's Table: the authors' nine departures, undone one at a time.

The faithful learner follows the authors' code, including its nine departures from textbook
Q-learning (the fidelity switches, docs/reproduction.md). The ablation (``make ablation``,
``conf/sweep/ablation.yaml``) trains one swarm on two maps with one switch at its textbook value
at a time, and with all nine; the authors' code itself is the paper sweep's run. This module
names each run by what it changed (:func:`fidelity_label`) and sets every variant beside the
authors' code and the paper's Table (:func:`ablation_records`, ``ablation.csv``, ``ablation.md``).

The switches' values come in as plain dictionaries (the authors' and the textbook values), so the
analysis needs nothing of the learner.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from uavswarm.analysis.paper import PAPER_N, Summary, read_paper_table
from uavswarm.analysis.paper import PAPER_TABLE as DEFAULT_PAPER_TABLE
from uavswarm.analysis.stats import ALPHA, welch_from_stats
from uavswarm.analysis.sweep import JobKey, Run, scan, sort_key
from uavswarm.analysis.table import Row, build_rows
from uavswarm.analysis.writers import csv_cell, fixed, from_csv_cell, md_table, plus_minus, staged_outputs, write_csv
from uavswarm.errors import UavswarmError
from uavswarm.results import config_differences

AUTHORS = "authors"
TEXTBOOK = "textbook (all nine)"


def fidelity_label(fidelity: Mapping[str, str], authors: Mapping[str, str], textbook: Mapping[str, str]) -> str:
    """``authors``, ``textbook (all nine)``, or the switches that differ from the authors' code
    (``td_target=max_value``; several joined by ``, ``). A switch missing from ``fidelity`` has the
    authors' value, as in a results file written before it existed."""
    changed = [k for k in authors if fidelity.get(k, authors[k]) != authors[k]]
    if not changed:
        return AUTHORS
    if all(fidelity.get(k) == textbook[k] for k in authors):
        return TEXTBOOK
    return ", ".join(f"{k}={fidelity[k]}" for k in changed)


ABLATION_COLUMNS = ["map", "uavs", "mode", "model", "variant", "paper_mean", "paper_std", "mean", "std", "n",
                    "n_seeds", "ratio_paper", "welch_p_paper", "ratio_authors", "welch_p_authors",
                    "covered_episodes", "episodes", "greedy_covered"]  # fmt: skip


def _p(a: Summary, b: Summary | None) -> float | None:
    if b is None or a.mean is None or b.mean is None:
        return None
    return welch_from_stats(a.mean, a.std, a.n, b.mean, b.std, b.n).p_value


def _ratio(a: Summary, b: Summary | None) -> float | None:
    return a.mean / b.mean if b is not None and a.mean is not None and b.mean else None


def ablation_records(
    runs: Sequence[Run], authors: Mapping[str, str], textbook: Mapping[str, str], paper: Mapping[JobKey, Summary]
) -> list[dict]:
    """Per configuration and variant (columns :data:`ABLATION_COLUMNS`): the best total actions over
    the seeds, against the paper's cell and the authors' code (ratio and Welch's p from summary
    statistics), the covering training episodes and the covering greedy rollouts. The authors'
    variant comes first; configurations without one are left out (nothing to compare with)."""
    groups: dict[tuple[JobKey, str], list[Run]] = {}
    for run in runs:
        label = fidelity_label(run.results["config"].get("fidelity", {}), authors, textbook)
        groups.setdefault((run.key, label), []).append(run)
    rows = {group: build_rows(members)[0] for group, members in groups.items()}
    records = []
    for key in sorted({k for k, _ in rows}, key=sort_key):
        base = rows.get((key, AUTHORS))
        if base is None:
            continue
        reference = Summary.of(base.best_values)
        _check_comparable(base, [rows[(k, v)] for k, v in rows if k == key and v != AUTHORS])
        others = sorted((v for k, v in rows if k == key and v != AUTHORS), key=_variant_order(authors))
        variants = [AUTHORS, *others]
        for variant in variants:
            row: Row = rows[(key, variant)]
            ours = Summary.of(row.best_values)
            p = paper.get(key)
            episodes = [e for s in row.seeds for e in s.episodes]
            records.append(
                {
                    **key._asdict(),
                    "variant": variant,
                    "paper_mean": csv_cell(p and p.mean),
                    "paper_std": csv_cell(p and p.std),
                    "mean": csv_cell(ours.mean),
                    "std": csv_cell(ours.std),
                    "n": ours.n,
                    "n_seeds": len(row.seeds),
                    "ratio_paper": csv_cell(_ratio(ours, p)),
                    "welch_p_paper": csv_cell(_p(ours, p)),
                    "ratio_authors": csv_cell(_ratio(ours, reference) if variant != AUTHORS else None),
                    "welch_p_authors": csv_cell(_p(ours, reference) if variant != AUTHORS else None),
                    "covered_episodes": sum(bool(e["covered"]) for e in episodes),
                    "episodes": len(episodes),
                    "greedy_covered": len(row.eval_values),
                }
            )
    return records


def _check_comparable(base: Row, variants: Sequence[Row]) -> None:
    """Refuse variants that differ from the authors' runs in more than the fidelity switches."""
    plain = {k: v for k, v in base.settings.items() if k != "fidelity"}
    for row in variants:
        diff = config_differences(plain, {k: v for k, v in row.settings.items() if k != "fidelity"})
        if diff:
            shown = "; ".join(f"{k} {a!r} vs {b!r}" for k, a, b in diff[:3])
            raise UavswarmError(
                f"{base.key.label}: the authors' runs in {base.dirs[0]} and the variant in {row.dirs[0]} differ in "
                f"more than the fidelity switches ({shown}): the ablation compares like with like"
            )


def _variant_order(authors: Mapping[str, str]):
    switches = list(authors)

    def key(variant: str) -> tuple[int, str]:
        first = variant.split("=")[0]
        return (switches.index(first), variant) if first in switches else (len(switches), variant)

    return key


def ablation_markdown(records: Sequence[dict], sources: Sequence[Path]) -> str:
    """``ablation.md``: per configuration, every variant beside the authors' code and the paper."""
    lines = [
        "# The authors' departures from textbook Q-learning, undone one at a time",
        "",
        f"Runs: {', '.join(f'`{s}`' for s in sources)}. Best total actions: mean ± std over the seeds that "
        f"covered the map (n of the seeds); × and p: the ratio of the means and Welch's test from summary "
        f"statistics (alpha {ALPHA}) against the authors' code and against the paper's Table (n = {PAPER_N}). "
        "Covering episodes: training episodes that covered the map, of all; greedy: seeds whose final "
        "greedy policy covers it.",
    ]
    for key in dict.fromkeys((r["map"], r["uavs"], r["mode"], r["model"]) for r in records):
        group = [r for r in records if (r["map"], r["uavs"], r["mode"], r["model"]) == key]
        paper = plus_minus(from_csv_cell(group[0]["paper_mean"]), from_csv_cell(group[0]["paper_std"]))
        lines += ["", f"## {key[0]}, {key[1]} UAVs, {key[2]}, {key[3]} (paper: {paper})", ""]
        body = []
        for r in group:
            best = "none covered" if r["mean"] == "" else plus_minus(r["mean"], from_csv_cell(r["std"]))
            body.append(
                [
                    r["variant"],
                    f"{best} ({r['n']}/{r['n_seeds']})",
                    _versus(r["ratio_authors"], r["welch_p_authors"]),
                    _versus(r["ratio_paper"], r["welch_p_paper"]),
                    f"{r['covered_episodes']}/{r['episodes']}",
                    f"{r['greedy_covered']}/{r['n_seeds']}",
                ]
            )
        lines += md_table(
            ["Variant", "Best total actions", "× authors (p)", "× paper (p)", "Covering episodes", "Greedy covers"],
            body,
        )
    return "\n".join(lines) + "\n"


def _versus(ratio, p) -> str:
    if ratio == "":
        return "–"
    return f"{fixed(ratio, 2)} ({'–' if p == '' else f'{p:.2g}'})"


OUTPUTS = ("ablation.csv", "ablation.md")


@dataclass
class AblationReport:
    """What :func:`write_ablation_report` wrote."""

    directory: Path
    configurations: int
    variants: int
    files: list[Path]


def write_ablation_report(
    directory: str | Path,
    authors: Mapping[str, str],
    textbook: Mapping[str, str],
    others: Sequence[str | Path] = (),
    paper_table: str | Path | None = None,
) -> AblationReport:
    """Write ``ablation.csv`` and ``ablation.md`` into ``directory`` from its runs and, for the same
    configurations, those under ``others`` (the paper sweep holds the authors' code). All or none.

    Raises :class:`UavswarmError` when a directory is missing, no configuration has both the
    authors' code and a variant, or the paper's table is malformed.
    """
    directory = Path(directory)
    sources = [directory, *map(Path, others)]
    for source in sources:
        if not source.is_dir():
            raise UavswarmError(f"directory not found: {source}")
    runs = scan(directory).runs
    keys = {run.key for run in runs}
    max_cycles = {run.results["config"].get("max_cycles") for run in runs}
    # the others lend the same configurations under the same budget only (the paper sweep's run
    # of the authors' code; not, say, a budget experiment's shorter runs of it)
    runs += [
        run
        for source in sources[1:]
        for run in scan(source).runs
        if run.key in keys and run.results["config"].get("max_cycles") in max_cycles
    ]
    paper = read_paper_table(DEFAULT_PAPER_TABLE if paper_table is None else paper_table)
    records = ablation_records(runs, authors, textbook, paper)
    if len(records) <= len({(r["map"], r["uavs"], r["mode"], r["model"]) for r in records}):
        raise UavswarmError(
            f"no configuration in {', '.join(map(str, sources))} has both the authors' code and a variant: "
            "run `make ablation` (the authors' code is the paper sweep's run)"
        )
    with staged_outputs(directory, OUTPUTS) as staging:
        write_csv(staging / "ablation.csv", ABLATION_COLUMNS, records)
        (staging / "ablation.md").write_text(ablation_markdown(records, sources))
    configurations = len({(r["map"], r["uavs"], r["mode"], r["model"]) for r in records})
    return AblationReport(directory, configurations, len(records) - configurations, [directory / n for n in OUTPUTS])
