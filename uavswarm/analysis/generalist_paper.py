"""The generalist's paper cases beside the paper's Table and the reproduction (``compare --generalist``).

``make generalist-table`` plans the 15 paper cases with the generalist policy (one policy for
every map; no mode) beside the optimum. This puts each of those rows next to what the paper and
the reproduction of its system give for the same map and number of UAVs: the paper's published
Table (proposed system, mean ± std of the best total actions; local and global networks for 2 and 3
UAVs) and, from a paper sweep, the reproduced proposed system's mean best total actions, labelled
with that sweep's protocol (:func:`uavswarm.analysis.paper.protocol_label`). Writes ``paper.md``
beside the generalist table's CSV, all or none.
"""

from __future__ import annotations

import csv
from pathlib import Path

from uavswarm.analysis import paper as published
from uavswarm.analysis.sweep import MODES, JobKey, scan
from uavswarm.analysis.table import build_rows
from uavswarm.analysis.writers import fixed, md_table, plus_minus, staged_outputs
from uavswarm.errors import UavswarmError
from uavswarm.results import mean_std

OUTPUT = "paper.md"


def _paper_rows(table_csv: Path) -> list[dict]:
    try:
        with table_csv.open(newline="") as f:
            rows = [r for r in csv.DictReader(f) if r.get("split") == "paper"]
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise UavswarmError(f"cannot read the generalist table {table_csv}: {error}") from None
    needed = {"case", "uavs", "reference", "proven", "policy_total", "policy+search_total", "optimal_total"}
    if not rows or not needed <= set(rows[0]):
        raise UavswarmError(f"{table_csv}: no paper case with the generalist table's columns (make generalist-table)")
    return rows


def generalist_beside_paper(table_csv: str | Path, paper_dir: str | Path | None = None) -> str:
    """The Markdown of the comparison (see the module docstring), also written to ``paper.md``
    beside ``table_csv``.

    Raises:
        UavswarmError: the table cannot be read or holds no paper case, the paper sweep directory
            is missing, or the paper's Table is malformed.
    """
    table_csv = Path(table_csv)
    rows = _paper_rows(table_csv)
    table = published.read_paper_table()
    reproduced: dict[JobKey, list[int]] = {}
    label = None
    if paper_dir is not None:
        if not Path(paper_dir).is_dir():
            raise UavswarmError(f"paper sweep directory not found: {paper_dir}")
        found = [r for r in build_rows(scan(Path(paper_dir)).runs) if r.key.model == published.PROPOSED]
        reproduced = {r.key: r.best_values for r in found}
        label = published.protocol_label(found, Path(paper_dir).resolve().name)
    header = ["case", "optimum", "policy (greedy)", "policy + search"]
    for mode in MODES:
        header.append(f"paper's Table, {mode} (published)")
        if label:
            header.append(f"reproduction, {mode}")
    body = []
    for r in rows:
        name = r["case"].removeprefix("paper-").split("-")[0]
        uavs = int(r["uavs"])
        reference = int(r["reference"])
        line = [r["case"], f"{reference}" + ("" if r["proven"] == "True" else " (bound)")]
        for col in ("policy_total", "policy+search_total"):
            line.append(f"{int(r[col])} ({int(r[col]) / reference:.2f})")
        for mode in MODES:
            key = JobKey(name, uavs, "local" if uavs == 1 else mode, published.PROPOSED)
            cell = table.get(key)
            same = uavs == 1 and mode == MODES[1]  # one UAV: the baseline, in both columns
            line.append("= local" if same else (plus_minus(cell.mean, cell.std) if cell else "–"))
            if label:
                values = reproduced.get(key)
                if same:
                    line.append("= local")
                else:
                    s = mean_std(values) if values else None
                    line.append(plus_minus(s["mean"], s["std"]) if s else "not in the sweep")
        body.append(line)
    text = "\n".join(
        [
            "# The generalist on the paper's cases, beside the paper's Table",
            "",
            "Total actions (ratio to the proven optimum): the generalist policy's greedy plan and its plan with "
            "10 s of search (`make generalist-table`), beside the paper's published Table for the proposed system "
            f"(mean ± std of the best training episode over {published.PAPER_N} seeds; its runs were cut by a "
            "wall-clock limit)"
            + (f". Reproduction: {label}, mean ± std of the best training episode." if label else "."),
            "The generalist plans a map without training on it and has no local or global mode; the paper's "
            "numbers are of a system trained on that map, 30 episodes, its best episode.",
            "",
            *md_table(header, body),
            "",
            f"Policy mean ratio to the optimum over the {len(rows)} cases: greedy "
            f"{fixed(sum(int(r['policy_total']) / int(r['reference']) for r in rows) / len(rows), 3)}, with search "
            f"{fixed(sum(int(r['policy+search_total']) / int(r['reference']) for r in rows) / len(rows), 3)}.",
        ]
    )
    text += "\n"
    with staged_outputs(table_csv.parent, [OUTPUT]) as staging:
        (staging / OUTPUT).write_text(text)
    return text
