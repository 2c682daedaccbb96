"""The planners' figures on every case of the benchmark suite (:mod:`uavswarm.task.suite`).

``python -m uavswarm.planners.baselines [--split test,validation,paper] [--time-limit 60]
[--out docs/generalist/baselines.csv] [--only NAME ...] [--planners P,...]`` runs ``optimal`` (one
CP-SAT worker), ``greedy``, ``partition`` and ``boustrophedon`` (or the ``--planners`` named) on
each case with the same time limit and writes one CSV row per (case, planner), then prints per
split and planner the mean ratio to the reference (the proven optimum, else the best proven bound
of any row of the case). The file is rewritten atomically after each case, so a kill
loses at most that case; run again, it keeps its rows and computes only the missing pairs. A
planner that refuses a case (its model-size guard, no plan in time) gets a row with empty
figures and the reason in ``error``, so it is not retried.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
from pathlib import Path

from uavswarm.errors import UavswarmError, exit_on_user_error, one_line_parser_errors
from uavswarm.planners.core import CLASSICAL, PLANNERS, make_plan
from uavswarm.task.suite import SPLITS, Case, case, cases

COLUMNS = (
    *("case", "split", "height", "width", "free_cells", "uavs", "planner"),
    *("total_actions", "cycles", "sum_path_lengths", "bound", "optimal", "seconds", "error"),
)
INT_COLUMNS = ("height", "width", "free_cells", "uavs", "total_actions", "cycles", "sum_path_lengths", "bound")
DEFAULT_OUT = Path("docs/generalist/baselines.csv")
DEFAULT_TIME_LIMIT = 60.0


def baseline_row(item: Case, planner: str, time_limit: float) -> dict[str, str]:
    """The CSV row (strings) of ``planner`` on ``item``."""
    layout = item.layout()
    row = {
        "case": item.name,
        "split": item.split,
        "height": str(layout.height),
        "width": str(layout.width),
        "free_cells": str(layout.free_cells),
        "uavs": str(item.uavs),
        "planner": planner,
    }
    options = {"workers": 1} if planner == "optimal" else {}
    try:
        plan = make_plan(layout, planner, time_limit=time_limit, **options)
    except UavswarmError as error:
        return {**row, **dict.fromkeys(COLUMNS[7:-1], ""), "error": " ".join(str(error).split())}
    figures = (plan.total_actions, plan.cycles, plan.sum_path_lengths, plan.bound)
    return {
        **row,
        **dict(zip(COLUMNS[7:11], map(str, figures), strict=True)),
        "optimal": "true" if plan.optimal else "false",
        "seconds": f"{plan.seconds:.3f}",
        "error": "",
    }


def read_rows(path: Path, columns: tuple[str, ...] = COLUMNS, what: str = "baselines") -> list[dict[str, str]]:
    """The rows of a CSV file whose header must be ``columns`` (one error line otherwise)."""
    with path.open(newline="") as file:
        reader = csv.DictReader(file)
        if tuple(reader.fieldnames or ()) != columns:
            raise UavswarmError(f"{path}: not a {what} file (its columns are not {','.join(columns)})")
        return list(reader)


def write_rows(path: Path, rows: list[dict], columns: tuple[str, ...] = COLUMNS) -> None:
    """Write ``rows`` under the header ``columns``, atomically."""
    text = io.StringIO()
    writer = csv.DictWriter(text, columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text.getvalue())
    os.replace(tmp, path)  # a crash never leaves half a file


def run_baselines(
    items: list[Case], out: Path, time_limit: float, planners: tuple[str, ...] = CLASSICAL
) -> list[dict[str, str]]:
    """Compute the missing (case, ``planners``) rows of ``items`` into ``out`` and return all its rows."""
    if not (math.isfinite(time_limit) and time_limit > 0):  # else every row would record the refusal
        raise UavswarmError(f"--time-limit must be a positive number of seconds, got {time_limit:g}")
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = read_rows(out) if out.exists() else []
    done = {(row["case"], row["planner"]) for row in rows}
    for item in items:
        missing = [p for p in planners if (item.name, p) not in done]
        for planner in missing:
            row = baseline_row(item, planner, time_limit)
            rows.append(row)
            done.add((item.name, planner))
            figures = row["error"] or f"{row['total_actions']} actions, optimal {row['optimal']}, {row['seconds']} s"
            print(f"[baselines] {item.name} {planner}: {figures}", flush=True)
        if missing:
            write_rows(out, rows)
    return rows


def ratio_lines(rows: list[dict[str, str]], items: list[Case]) -> list[str]:
    """Per split and planner, the mean total actions over the reference of each case of ``items``:
    its proven optimum, else the highest proven bound among its rows (every bound is a proof)."""
    by_case: dict[str, list[dict[str, str]]] = {}
    for row in rows:
        by_case.setdefault(row["case"], []).append(row)
    ratios: dict[tuple[str, str], list[float]] = {}
    for item in items:
        mine = [r for r in by_case.get(item.name, []) if r["total_actions"]]
        if not mine:
            continue
        proven = [int(r["total_actions"]) for r in mine if r["optimal"] == "true"]
        reference = min(proven) if proven else max(int(r["bound"]) for r in mine)
        for r in mine:
            ratios.setdefault((item.split, r["planner"]), []).append(int(r["total_actions"]) / reference)
    return [
        f"[baselines] {split:<10} {planner:<14} mean ratio to the reference {sum(v) / len(v):.3f} over {len(v)} case(s)"
        for (split, planner), v in sorted(ratios.items())
    ]


def read_baselines(path: str | Path) -> dict[tuple[str, str], dict]:
    """The rows of a baselines CSV by (case, planner), typed: ints (None when empty), ``optimal``
    a bool, ``seconds`` a float (None when empty), ``error`` a string."""
    found = {}
    for row in read_rows(Path(path)):
        typed: dict = dict(row)
        for key in INT_COLUMNS:
            typed[key] = int(row[key]) if row[key] else None
        typed["optimal"] = row["optimal"] == "true"
        typed["seconds"] = float(row["seconds"]) if row["seconds"] else None
        found[(row["case"], row["planner"])] = typed
    return found


def main(argv: list[str] | None = None) -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m uavswarm.planners.baselines", description=__doc__.split("\n")[0])
    parser.add_argument("--split", default="test,validation,paper", help="comma-separated: " + ", ".join(SPLITS))
    parser.add_argument("--time-limit", type=float, default=DEFAULT_TIME_LIMIT, help="seconds per planner and case")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--only", nargs="+", metavar="NAME", help="just these cases (of the splits chosen)")
    parser.add_argument("--planners", default=",".join(CLASSICAL), help="comma-separated planners to run")
    one_line_parser_errors(parser)
    args = parser.parse_args(argv)
    try:
        items = [c for split in args.split.split(",") for c in cases(split.strip())]
        if args.only:
            wanted = {case(name).name for name in args.only}
            items = [c for c in items if c.name in wanted]
        if not items:
            raise UavswarmError(f"no case of --split {args.split} is named in --only")
        planners = tuple(dict.fromkeys(p.strip() for p in args.planners.split(",") if p.strip()))
        unknown = [p for p in planners if p not in PLANNERS or p == "policy"]
        if unknown or not planners:
            known = ", ".join(p for p in PLANNERS if p != "policy")
            raise UavswarmError(
                f"--planners: unknown {', '.join(unknown) or 'none given'} (choose from {known}; "
                "the policy has its own table)"
            )
        rows = run_baselines(items, args.out, args.time_limit, planners)
        for line in ratio_lines(rows, items):
            print(line)
    except UavswarmError as error:
        exit_on_user_error(error)


if __name__ == "__main__":
    main()
