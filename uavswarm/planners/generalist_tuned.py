"""The generalist fine-tuned on each paper case, beside its zero-shot plans: ``make generalist-tune``.

``python -m uavswarm.planners.generalist_tuned [--runs outputs/generalist/tune] [--table
docs/generalist/table.csv] [--out docs/generalist/tuned.md]`` reads the ``training.json`` of
every fine-tuning run ``RUNS/<case>/`` (``python -m uavswarm.generalist init=... tune_map=<case>
out=RUNS/<case>``) and the zero-shot figures of the same case from ``make generalist-table``'s
``table.csv``, and writes per case: the optimum, the zero-shot greedy flight and search (10 s),
the fine-tuned run's best flight and its tuned network's greedy flight (the kept weights), the
latter's ratio to the optimum, the rounds, the seconds after which the kept weights were written
(the end of the first round whose greedy flight was that short) and the run's seconds, and the
target's count: the kept weights within 1.05 times the optimum, written within 5 minutes. A case tuned
with ``tune_mode=local`` too (``out=RUNS/<case>-local``) has a second row: the paper's 25
configurations are its 5 one-UAV cases and its 10 cases of 2-3 UAVs in both modes.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from statistics import mean

from uavswarm.errors import UavswarmError, exit_on_user_error, one_line_parser_errors
from uavswarm.task.suite import case as suite_case

TARGET_RATIO = 1.05
TARGET_SECONDS = 300.0
LOCAL_SUFFIX = "-local"  # RUNS/<case>-local: the case fine-tuned with tune_mode=local


def tuned_row(case: dict, mode: str, summary: Path, table: Path) -> dict:
    """The figures of the finished run ``summary`` of ``case`` (a row of ``table``) in ``mode``."""
    try:
        run = json.loads(summary.read_text())
        if not isinstance(run, dict) or run.get("tune_map") != case["case"]:
            raise UavswarmError(f"{summary}: not a search fine-tuning run of {case['case']}")
        if run.get("config", {}).get("tune_mode", "global") != ("global" if mode == "any" else mode):
            raise UavswarmError(f"{summary}: not a tune_mode={mode} run (a {mode} run's folder)")
        reference = int(case["reference"])
        greedy = int(run["tuned_greedy_total_actions"])
        kept = min(float(e["seconds"]) for e in run["history"] if int(e["tuned_greedy_total_actions"]) == greedy)
        return {
            "case": case["case"],
            "mode": mode,
            "optimum": reference,
            "zero_shot": int(case["policy_total"]),
            "zero_shot_search": int(case["policy+search_total"]),
            "tuned_best": int(run["best_total_actions"]),
            "tuned_greedy": greedy,
            "ratio": greedy / reference,
            "rounds": int(run["steps"]),
            "kept_seconds": kept,
            "seconds": float(run["seconds"]),
        }
    # bad JSON (JSONDecodeError) and a history without rounds (min of nothing) are ValueErrors
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise UavswarmError(f"{summary} or {table}: unreadable figures for {case['case']} ({error})") from None


def tuned_rows(runs: Path, table: Path) -> list[dict]:
    """One row per paper case of ``table`` and mode that has a finished run under ``runs``:
    ``RUNS/<case>`` (``tune_mode=global``) and ``RUNS/<case>-local`` (``tune_mode=local``)."""
    if not table.is_file():
        raise UavswarmError(f"{table}: no generalist table (run make generalist-table)")
    with table.open(newline="") as file:
        cases = list(csv.DictReader(file))
    needed = {"case", "split", "reference", "policy_total", "policy+search_total"}
    if not cases or not needed <= set(cases[0]):
        raise UavswarmError(f"{table}: not a generalist table (it lacks {', '.join(sorted(needed))})")
    rows = []
    for case in cases:
        if case["split"] != "paper":
            continue
        if suite_case(case["case"]).uavs == 1:  # one UAV: both modes are the one network
            runs_of_case = [("any", runs / case["case"])]
        else:
            runs_of_case = [("global", runs / case["case"]), ("local", runs / f"{case['case']}{LOCAL_SUFFIX}")]
        for mode, folder in runs_of_case:
            summary = folder / "training.json"
            if summary.is_file():
                rows.append(tuned_row(case, mode, summary, table))
    if not rows:
        raise UavswarmError(f"{runs}: no finished fine-tuning run of a paper case (run make generalist-tune)")
    return rows


def markdown(rows: list[dict]) -> str:
    """The table, and the target's line."""
    lines = [
        "| case | mode | optimum | zero-shot greedy | zero-shot search (10 s) | fine-tuned: best flight "
        "| its greedy flight | ratio | rounds | kept after (s) | seconds |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['mode']} | {r['optimum']} | {r['zero_shot']} | {r['zero_shot_search']} "
            f"| {r['tuned_best']} | {r['tuned_greedy']} | {r['ratio']:.3f} | {r['rounds']} | {r['kept_seconds']:.0f} "
            f"| {r['seconds']:.0f} |"
        )
    met = [r for r in rows if r["ratio"] <= TARGET_RATIO + 1e-9 and r["kept_seconds"] <= TARGET_SECONDS]
    lines += [
        "",
        f"Kept weights within {TARGET_RATIO} times the optimum, written within {TARGET_SECONDS:.0f} s: "
        f"{len(met)} of {len(rows)} runs; "
        f"mean ratio {mean(r['ratio'] for r in rows):.3f} (zero-shot greedy "
        f"{mean(r['zero_shot'] / r['optimum'] for r in rows):.3f}, search "
        f"{mean(r['zero_shot_search'] / r['optimum'] for r in rows):.3f}); "
        f"kept weights written after {max(r['kept_seconds'] for r in rows):.0f} s at most; "
        f"longest run {max(r['seconds'] for r in rows):.0f} s.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m uavswarm.planners.generalist_tuned", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--runs", type=Path, default=Path("outputs/generalist/tune"))
    parser.add_argument("--table", type=Path, default=Path("docs/generalist/table.csv"))
    parser.add_argument("--out", type=Path, default=Path("docs/generalist/tuned.md"))
    one_line_parser_errors(parser)
    args = parser.parse_args(argv)
    try:
        text = markdown(tuned_rows(args.runs, args.table))
    except UavswarmError as error:
        exit_on_user_error(error)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text, end="")
    print(f"table: {args.out}")


if __name__ == "__main__":
    main()
