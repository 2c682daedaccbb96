"""The generalist beside the yardsticks on the suite: ``make generalist-table``.

``python -m uavswarm.planners.generalist_table [--split test,paper] [--checkpoint FILE]
[--search-seconds 10] [--rollouts 100000] [--seed 0] [--baselines docs/generalist/baselines.csv]
[--out-dir docs/generalist]`` flies ``planner=policy`` on every case of the splits three times:
its greedy flight (``policy``), with the search (``policy+search``: up to ``--rollouts`` sampled
flights within ``--search-seconds``, by default as many as the time allows, from the random
stream ``--seed``), and with the search for half that time and the route local search of
``planner=improve`` from its best flight for the rest (``policy+polish``: ``planner.polish``,
:data:`POLISH_KICKS` kicks), into ``policy.csv`` (resumable like the baselines: rows already
there are kept; rows of another seed, or flown with another checkpoint, search time, rollouts
or polish, as ``policy.json`` beside them records, are refused), then writes
``table.md`` and ``table.csv``: per case the proven optimum or the best plan and proven bound,
every planner's total actions and makespan (cycles), ``planner=improve`` after 60 s among them
(from the baselines file: the classical planner the polish borrows from), the seconds each took,
the ratios to the optimum (or to the bound, an upper estimate of the ratio), and a summary against
the generalist's targets. None of the maps was trained on
(:func:`uavswarm.task.suite.held_out`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
from pathlib import Path
from statistics import mean

from uavswarm.algorithms.generalist.paths import forget_distances
from uavswarm.errors import UavswarmError, exit_on_user_error, one_line_parser_errors
from uavswarm.planners.baselines import DEFAULT_OUT as DEFAULT_BASELINES
from uavswarm.planners.baselines import read_baselines, read_rows, write_rows
from uavswarm.planners.core import make_plan
from uavswarm.planners.policy import SHIPPED_CHECKPOINT
from uavswarm.task.suite import SPLITS, Case, cases

POLICY_COLUMNS = (
    *("case", "split", "height", "width", "free_cells", "uavs", "planner"),
    *("total_actions", "cycles", "sum_path_lengths", "fallback_moves", "flights", "seconds", "seed"),
)
HEURISTICS = ("greedy", "partition", "boustrophedon")  # the generalist issue's "three heuristics"
# every constructive classical planner: the three, spanning-tree coverage and DARP+STC
CLASSICAL_PLANNERS = (*HEURISTICS, "stc", "darp")
BASELINE_PLANNERS = ("optimal", *CLASSICAL_PLANNERS, "improve")  # from the baselines file, 60 s each
POLICY_PLANNERS = ("policy", "policy+search", "policy+polish")
PLANNERS = (*BASELINE_PLANNERS, *POLICY_PLANNERS)
POLISH_KICKS = 1000  # policy+polish: planner.polish, planner=improve's default kicks
DEFAULT_OUT_DIR = Path("docs/generalist")
SETTINGS_FILE = "policy.json"  # beside policy.csv: what its rows were flown with
NUMBERS = ("height", "width", "free_cells", "uavs", "total_actions", "cycles", "sum_path_lengths")


def policy_row(
    item: Case, planner: str, checkpoint: str, search_seconds: float, rollouts: int, seed: int = 0
) -> dict[str, str]:
    """The CSV row of the policy's greedy flight (``policy``), its search (``policy+search``, from
    the random stream ``seed``) or its search and polish (``policy+polish``)."""
    layout = item.layout()
    search = planner != "policy"
    forget_distances()  # every plan from nothing, as a new map's
    plan = make_plan(
        layout,
        "policy",
        time_limit=search_seconds if search else 600.0,
        checkpoint=checkpoint,
        rollouts=rollouts if search else 0,
        seed=seed,
        polish=POLISH_KICKS if planner == "policy+polish" else 0,
    )
    figures = (plan.total_actions, plan.cycles, plan.sum_path_lengths)
    return {
        "case": item.name,
        "split": item.split,
        "height": str(layout.height),
        "width": str(layout.width),
        "free_cells": str(layout.free_cells),
        "uavs": str(item.uavs),
        "planner": planner,
        **dict(zip(("total_actions", "cycles", "sum_path_lengths"), map(str, figures), strict=True)),
        "fallback_moves": str(plan.details["fallback_moves"]),
        "flights": str(plan.details["flights"]),
        "seconds": f"{plan.seconds:.3f}",
        "seed": str(seed),
    }


def read_policy_rows(path: Path) -> list[dict[str, str]]:
    """The rows of a ``policy.csv``; one written before ``--seed`` existed (no ``seed`` column) is
    read as seed 0, the only seed of those tables. A row that is cut short or holds a figure that is
    not a non-negative number is one error line."""
    with path.open(newline="") as file:
        header = tuple(file.readline().strip().split(","))
    if header == POLICY_COLUMNS[:-1]:
        rows = [{**row, "seed": "0"} for row in read_rows(path, POLICY_COLUMNS[:-1], "policy results")]
    else:
        rows = read_rows(path, POLICY_COLUMNS, "policy results")
    for line, row in enumerate(rows, start=2):
        try:
            if None in row or None in row.values():
                raise ValueError("not as many fields as columns")
            figures = [int(row[k]) for k in (*NUMBERS, "fallback_moves", "flights", "seed")]
            if min(figures) < 0 or not float(row["seconds"]) >= 0:
                raise ValueError("a negative figure")
        except ValueError as error:
            raise UavswarmError(f"{path}: line {line} is not a row of policy results ({error})") from None
    return rows


def policy_settings(checkpoint: str, search_seconds: float, rollouts: int) -> dict:
    """What the rows of a ``policy.csv`` depend on besides the seed (a column of its own)."""
    weights = hashlib.sha256(Path(checkpoint).read_bytes()).hexdigest()
    return {
        "checkpoint_sha256": weights,
        "search_seconds": search_seconds,
        "rollouts": rollouts,
        "polish": POLISH_KICKS,
    }


def check_settings(out: Path, rows: list[dict], settings: dict) -> None:
    """Refuse to add rows to ``out`` that were flown with other settings than its earlier ones
    (``policy.json`` beside it); record them for a new file."""
    path = out.with_name(SETTINGS_FILE)
    if path.exists():
        try:
            saved = json.loads(path.read_text())
            differ = sorted(k for k in settings if saved.get(k) != settings[k])
        except (ValueError, AttributeError):
            raise UavswarmError(f"{path}: not a settings file of policy rows; give another --out-dir") from None
        if differ:
            raise UavswarmError(
                f"{out}: its rows were flown with other settings (differs in {', '.join(differ)}, "
                f"{path.name}): give another --out-dir"
            )
    elif rows:
        raise UavswarmError(
            f"{out}: rows without {SETTINGS_FILE} beside them (what they were flown with): give another --out-dir"
        )
    else:
        path.write_text(json.dumps(settings, indent=1) + "\n")


def check_arguments(out_dir: Path, search_seconds: float, rollouts: int, seed: int) -> None:
    """One error line for a setting no table can be flown with, before anything is written."""
    if not (math.isfinite(search_seconds) and search_seconds > 0):
        raise UavswarmError(f"--search-seconds must be a positive number of seconds, got {search_seconds:g}")
    if rollouts < 0 or seed < 0:
        raise UavswarmError(f"--rollouts and --seed must be non-negative, got {rollouts} and {seed}")
    if out_dir.exists() and not out_dir.is_dir():
        raise UavswarmError(f"--out-dir {out_dir}: a file, not a folder")


def run_policy(
    items: list[Case], out: Path, checkpoint: str, search_seconds: float, rollouts: int, seed: int = 0
) -> list[dict]:
    """Fly the missing (case, policy planner) rows of ``items`` into ``out``; all rows, typed."""
    check_arguments(out.parent, search_seconds, rollouts, seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = read_policy_rows(out) if out.exists() else []
    other = sorted({r["seed"] for r in rows} - {str(seed)})
    if other:
        raise UavswarmError(f"{out}: rows of --seed {', '.join(other)}, not {seed}: give another --out-dir")
    check_settings(out, rows, policy_settings(checkpoint, search_seconds, rollouts))
    done = {(r["case"], r["planner"]) for r in rows}
    for item in items:
        for planner in POLICY_PLANNERS:
            if (item.name, planner) in done:
                continue
            row = policy_row(item, planner, checkpoint, search_seconds, rollouts, seed)
            rows.append(row)
            write_rows(out, rows, POLICY_COLUMNS)
            print(
                f"[policy] {item.name} {planner}: {row['total_actions']} actions, {row['fallback_moves']} fallback, "
                f"{row['flights']} flight(s), {row['seconds']} s",
                flush=True,
            )
    return [{k: (v if k in ("case", "split", "planner") else float(v)) for k, v in r.items()} for r in rows]


def case_rows(items: list[Case], baselines: dict, policy: list[dict]) -> list[dict]:
    """One row per case: every planner's total actions, cycles and seconds, the reference and ratios."""
    flown = {(r["case"], r["planner"]): r for r in policy}
    out = []
    for item in items:
        found = {p: baselines.get((item.name, p)) for p in BASELINE_PLANNERS}
        found.update({p: flown.get((item.name, p)) for p in POLICY_PLANNERS})
        missing = [p for p, r in found.items() if r is None or r.get("total_actions") is None]
        if missing:
            raise UavswarmError(
                f"{item.name}: no figures for {', '.join(missing)} (run the baselines, "
                f"--planners {','.join(BASELINE_PLANNERS)}, and the policy)"
            )
        opt = found["optimal"]
        # every baseline's bound is proven, and the highest is the case's (rows computed before a
        # stronger bound carry the weaker one); an exact stage (optimal's, improve's) may prove the optimum
        bounds = [int(found[p]["bound"]) for p in BASELINE_PLANNERS if found[p].get("bound") is not None]
        optima = [int(found[p]["total_actions"]) for p in BASELINE_PLANNERS if found[p].get("optimal")]
        proven, bound = bool(optima), max(bounds)
        row = {
            "case": item.name,
            "split": item.split,
            "size": f"{int(opt['height'])}x{int(opt['width'])}",
            "cells": int(opt["height"]) * int(opt["width"]),
            "free_cells": int(opt["free_cells"]),
            "uavs": item.uavs,
            "proven": proven,
            "reference": min(optima) if proven else bound,
            "bound": bound,
            "best_known": min(int(r["total_actions"]) for r in found.values()),
            "fallback_moves": int(found["policy"]["fallback_moves"]),
            "search_fallback_moves": int(found["policy+search"]["fallback_moves"]),
            "flights": int(found["policy+search"]["flights"]),
        }
        best = min(CLASSICAL_PLANNERS, key=lambda p: int(found[p]["total_actions"]))  # the first of equals
        row["classical_best"] = best
        row["classical_total"] = int(found[best]["total_actions"])
        row["classical_ratio"] = row["classical_total"] / row["reference"]
        for planner, r in found.items():
            row[f"{planner}_total"] = int(r["total_actions"])
            row[f"{planner}_cycles"] = int(r["cycles"])
            row[f"{planner}_seconds"] = float(r["seconds"])
            row[f"{planner}_ratio"] = int(r["total_actions"]) / row["reference"]
        out.append(row)
    return out


def summary_lines(rows: list[dict]) -> list[str]:
    """The targets of the generalist issue, each measured on ``rows``."""

    def share(selected: list[dict], key: str) -> str:
        return f"{mean(r[key] for r in selected):.3f}" if selected else "n/a"

    lines = []
    zero = [r for r in rows if r["fallback_moves"] == 0]
    lines.append(f"- zero-shot greedy flights with 0 fallback moves: {len(zero)} of {len(rows)} cases")
    small = [r for r in rows if r["split"] == "test" and r["cells"] <= 100 and r["proven"]]
    lines.append(
        f"- test maps up to 10x10 with a proven optimum ({len(small)}): mean ratio greedy policy "
        f"{share(small, 'policy_ratio')} (target 1.10), with search {share(small, 'policy+search_ratio')} (target 1.03)"
    )
    lines.append(
        f"  - with search and polish {share(small, 'policy+polish_ratio')}; improve after 60 s "
        f"{share(small, 'improve_ratio')}; the best classical planner of each map (of "
        f"{', '.join(CLASSICAL_PLANNERS)}) {share(small, 'classical_ratio')}"
    )
    large = [r for r in rows if r["split"] == "test" and r["cells"] >= 144]
    if large:

        def gain(planner: str, yardsticks: tuple[str, ...] = HEURISTICS) -> str:
            below = [1 - r[f"{planner}_total"] / min(r[f"{h}_total"] for h in yardsticks) for r in large]
            return f"{100 * mean(below):.1f}%"

        def fewer(planner: str) -> int:
            return sum(r[f"{planner}_total"] < r["classical_total"] for r in large)

        def beats(planner: str) -> int:
            return sum(r[f"{planner}_total"] <= r["optimal_total"] for r in large)

        lines.append(
            f"- test maps 12x12 to 32x32 ({len(large)}): total actions below the best heuristic by "
            f"{gain('policy')} (greedy policy) and {gain('policy+search')} (with search) on average "
            f"(target 10%); with search no worse than optimal after 60 s on {beats('policy+search')} of {len(large)}"
        )
        lines.append(
            f"  - with search and polish {gain('policy+polish')} below, no worse than optimal on "
            f"{beats('policy+polish')} of {len(large)}; improve after 60 s {gain('improve')} below, "
            f"on {beats('improve')} of {len(large)}; mean ratio to the reference: with search "
            f"{share(large, 'policy+search_ratio')}, with search and polish {share(large, 'policy+polish_ratio')}, "
            f"improve {share(large, 'improve_ratio')}"
        )
        lines.append(
            f"  - below the best classical planner of each map (of {', '.join(CLASSICAL_PLANNERS)}): greedy policy "
            f"{gain('policy', CLASSICAL_PLANNERS)} on average, fewer actions on {fewer('policy')} of {len(large)}; "
            f"with search {gain('policy+search', CLASSICAL_PLANNERS)}, on {fewer('policy+search')}; with search and "
            f"polish {gain('policy+polish', CLASSICAL_PLANNERS)}, on {fewer('policy+polish')}"
        )
    paper = [r for r in rows if r["split"] == "paper"]

    def within(planner: str) -> int:
        return sum(r[f"{planner}_ratio"] <= 1.10 for r in paper)

    lines.append(
        f"- paper cases ({len(paper)}): mean ratio to the optimum, greedy policy {share(paper, 'policy_ratio')} "
        f"(target 1.10), with search {share(paper, 'policy+search_ratio')}; worst greedy "
        f"{max((r['policy_ratio'] for r in paper), default=float('nan')):.3f}; the best classical planner of "
        f"each case {share(paper, 'classical_ratio')}"
    )
    lines.append(
        f"  - at most 1.10 times the optimum: greedy policy {within('policy')}, with search "
        f"{within('policy+search')}, with search and polish {within('policy+polish')} of {len(paper)} "
        f"(mean ratio {share(paper, 'policy+polish_ratio')})"
    )
    big = [r for r in rows if r["cells"] >= 1024 and r["uavs"] >= 8]
    if big:
        lines.append(
            f"- greedy policy plan time on 32x32 with 8 UAVs: {share(big, 'policy_seconds')} s (target 0.5 s, one core)"
        )
    return lines


def markdown(rows: list[dict], checkpoint: str, search_seconds: float, rollouts: int, seed: int = 0) -> str:
    """The table as markdown, with its summary."""
    head = (
        "| case | size | UAVs | free | optimum (or bound) | optimal 60 s | greedy | partition | boustrophedon "
        "| stc | darp | improve 60 s | policy | policy + search | policy + search + polish | policy fallback "
        "| seconds: optimal / policy / search / polish |"
    )
    lines = [
        f"Policy: `{checkpoint}`; search: up to {rollouts:,} sampled flights in {search_seconds:g} s, seed {seed}; "
        f"search + polish: the search for {search_seconds / 2:g} s, then planner=improve's route local search "
        f"({POLISH_KICKS:,} kicks at most) from its best flight until {search_seconds:g} s. "
        "Each cell: total actions / makespan (cycles), and the ratio of total actions to the optimum "
        "(or to the proven bound, marked ≥ and ↑, when the optimum is not proven).",
        "",
        head,
        "|" + "---|" * (head.count("|") - 1),
    ]
    for r in rows:
        ref = f"{r['reference']}" if r["proven"] else f"≥{r['bound']}"
        arrow = "" if r["proven"] else "↑"

        def cell(p: str, r=r, arrow=arrow) -> str:
            return f"{r[f'{p}_total']} / {r[f'{p}_cycles']} ({r[f'{p}_ratio']:.2f}{arrow})"

        lines.append(
            f"| {r['case']} | {r['size']} | {r['uavs']} | {r['free_cells']} | {ref} | "
            + " | ".join(cell(p) for p in PLANNERS)
            + f" | {r['fallback_moves']} | {r['optimal_seconds']:.1f} / {r['policy_seconds']:.2f} / "
            f"{r['policy+search_seconds']:.1f} / {r['policy+polish_seconds']:.1f} |"
        )
    lines += ["", "↑: ratio to the proven lower bound (the optimum is not proven), so the true ratio is lower.", ""]
    lines += ["Targets:", "", *summary_lines(rows)]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m uavswarm.planners.generalist_table", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--split", default="test,paper", help="comma-separated: " + ", ".join(SPLITS))
    parser.add_argument("--checkpoint", default=str(SHIPPED_CHECKPOINT))
    parser.add_argument("--search-seconds", type=float, default=10.0)
    parser.add_argument("--rollouts", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0, help="the search's random stream")
    parser.add_argument("--baselines", type=Path, default=DEFAULT_BASELINES)
    parser.add_argument("--out-dir", type=Path, default=DEFAULT_OUT_DIR)
    one_line_parser_errors(parser)
    args = parser.parse_args(argv)
    try:
        check_arguments(args.out_dir, args.search_seconds, args.rollouts, args.seed)
        items = [c for split in args.split.split(",") for c in cases(split.strip())]
        if not args.baselines.is_file():
            raise UavswarmError(f"{args.baselines}: no baselines file (run python -m uavswarm.planners.baselines)")
        baselines = read_baselines(args.baselines)
        import torch

        from uavswarm.planners.policy import network

        torch.set_num_threads(1)
        network(args.checkpoint)  # loaded once, outside the timed plans
        policy = run_policy(
            items, args.out_dir / "policy.csv", args.checkpoint, args.search_seconds, args.rollouts, args.seed
        )
        rows = case_rows(items, baselines, policy)
    except UavswarmError as error:
        exit_on_user_error(error)
    write_rows(args.out_dir / "table.csv", rows, tuple(rows[0]))
    shown = os.path.relpath(args.checkpoint) if Path(args.checkpoint).is_absolute() else args.checkpoint
    (args.out_dir / "table.md").write_text(markdown(rows, shown, args.search_seconds, args.rollouts, args.seed))
    print("\n".join(summary_lines(rows)))
    print(f"table: {args.out_dir / 'table.md'}")


if __name__ == "__main__":
    main()
