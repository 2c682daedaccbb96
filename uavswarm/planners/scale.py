"""The planners at field scale: ``python -m uavswarm.bench scale [--time-limit S] [--out DIR]``.

Generated maps (:mod:`uavswarm.task.generator`: 10% obstacles, blocks, one start per UAV) from
16x16 with 3 UAVs to 256x256 with 100 UAVs; every classical planner and ``improve`` on each, and the
generalist policy (``policy``: its greedy flight; ``policy+polish``: its search and the route local
search from its best flight, in the time limit) where the map flies without the environment
(:data:`~uavswarm.algorithms.generalist.flight.MAX_FREE_CELLS`); each plan in a fresh process (so
that its peak memory is its own), with the time limit, the policy's weights loaded before its clock
starts. Per size and planner it prints and writes (``scale.csv``, ``scale.md`` and ``scale.png`` in
``--out``, default ``docs/planners/``): total actions, makespan (cycles), the proven lower bounds of
both, the gaps to them (``value / bound - 1``: how far above the optimum the plan may be), seconds
and peak memory.
``optimal`` runs only where its model fits (:data:`uavswarm.planners.optimal.MAX_MODEL_BOOLEANS`).
"""

from __future__ import annotations

import argparse
import csv
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

from uavswarm.errors import UavswarmError
from uavswarm.planners.bounds import Bounds
from uavswarm.planners.core import CLASSICAL, make_plan
from uavswarm.planners.generalist_table import POLISH_KICKS
from uavswarm.planners.grid import Grid
from uavswarm.task.generator import MapSpec, generate_map

SIZES = ((16, 3), (32, 8), (64, 16), (128, 32), (256, 100))
# the learned planner beside them: the generalist's greedy flight, and its search with the polish
# (planner.polish, the generalist table's kicks) in the time limit; planner options per name
POLICY_PLANNERS = {"policy": {}, "policy+polish": {"rollouts": 100_000, "polish": POLISH_KICKS}}
PLANNERS = (*CLASSICAL, "stc", "darp", "improve", *POLICY_PLANNERS)
COLUMNS = (
    *("size", "uavs", "free_cells", "planner", "total_actions", "bound_total", "gap_total"),
    *("cycles", "bound_makespan", "gap_makespan", "seconds", "peak_mib", "error"),
)
DEFAULT_OUT = Path("docs/planners")


def scale_map(size: int, uavs: int):
    """The benchmark's map of ``size x size`` for ``uavs`` UAVs (fixed seed)."""
    return generate_map(MapSpec(size, size, 0.1, "blocks", "spread", uavs, seed=size))


def peak_resident_kib() -> int:
    """This process's peak resident memory (``VmHWM``; ``ru_maxrss`` would carry the parent's
    peak across the fork and exec that started it)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # not Linux: the best available


def one_plan(size: int, uavs: int, planner: str, time_limit: float) -> dict:
    """Plan one case in this process; the row of :data:`COLUMNS` (peak memory of this process)."""
    layout = scale_map(size, uavs)
    row = {"size": f"{size}x{size}", "uavs": uavs, "free_cells": layout.free_cells, "planner": planner}
    options = POLICY_PLANNERS.get(planner)
    if options is not None:
        # imported here: torch would add its few hundred MiB to every classical planner's peak
        from uavswarm.algorithms.generalist.policy import flies_alone
        from uavswarm.planners.policy import SHIPPED_CHECKPOINT, network

        if not flies_alone(layout):
            # TurnCoverageEnv's whole-map searches at every action: the greedy flight of 128x128 with
            # 32 UAVs took 262 s there, 45 s without it; 256x256 with 100 has four times the cells
            return {**row, "error": "not run: past the flight's free-cell limit the policy flies in the environment"}

        network(str(SHIPPED_CHECKPOINT))  # loaded before the clock starts, as the generalist table does
    started = time.perf_counter()
    try:
        plan = make_plan(layout, planner if options is None else "policy", time_limit=time_limit, **(options or {}))
    except UavswarmError as error:
        return {**row, "error": " ".join(str(error).split())}
    makespan_bound = Bounds(Grid(layout)).lower_bound("makespan")
    row.update(
        total_actions=plan.total_actions,
        bound_total=plan.bound,
        gap_total=round(plan.total_actions / plan.bound - 1, 4),
        cycles=plan.cycles,
        bound_makespan=makespan_bound,
        gap_makespan=round(plan.cycles / makespan_bound - 1, 4),
        seconds=round(time.perf_counter() - started, 3),
        peak_mib=round(peak_resident_kib() / 1024, 1),
        error="",
    )
    return row


def bench_scale(args: argparse.Namespace) -> None:
    """Every classical planner on every size, each in its own process (see the module docstring)."""
    time_limit = float(getattr(args, "time_limit", None) or 60.0)
    out = Path(getattr(args, "out", None) or DEFAULT_OUT)
    print(f"[scale] sizes={','.join(f'{s}x{s}/{n}' for s, n in SIZES)} planners={','.join(PLANNERS)} "
          f"time_limit={time_limit:g}s objective=total_actions, one process per plan")  # fmt: skip
    rows = []
    for size, uavs in SIZES:
        for planner in PLANNERS:
            spec = json.dumps([size, uavs, planner, time_limit])
            done = subprocess.run(
                [sys.executable, "-m", "uavswarm.planners.scale", spec], capture_output=True, text=True, check=False
            )
            if done.returncode != 0:
                last = (done.stderr.strip().splitlines() or ["no output"])[-1]
                row = {"size": f"{size}x{size}", "uavs": uavs, "planner": planner, "error": last}
            else:
                row = json.loads(done.stdout)
            rows.append(row)
            if row.get("error"):
                print(f"[scale] {row['size']:>7} {uavs:>3} UAVs {planner:<14} {row['error']}")
            else:
                print(
                    f"[scale] {row['size']:>7} {uavs:>3} UAVs {planner:<14} total {row['total_actions']:>7} "
                    f"(bound {row['bound_total']}, gap {100 * row['gap_total']:5.1f}%) makespan {row['cycles']:>6} "
                    f"(bound {row['bound_makespan']}, gap {100 * row['gap_makespan']:5.1f}%) "
                    f"{row['seconds']:8.2f} s {row['peak_mib']:7.1f} MiB"
                )
    out.mkdir(parents=True, exist_ok=True)
    with (out / "scale.csv").open("w", newline="") as file:
        writer = csv.DictWriter(file, COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: row.get(k, "") for k in COLUMNS} for row in rows)
    (out / "scale.md").write_text(markdown_table(rows))
    figure(rows, out / "scale.png")
    print(f"[scale] table: {out / 'scale.csv'} and {out / 'scale.md'}, figure: {out / 'scale.png'}")


def markdown_table(rows: list[dict]) -> str:
    """The rows as the README's Markdown table (a refusal in one short cell)."""
    lines = [
        "| map | UAVs | free cells | planner | total actions (bound, gap) | makespan (bound, gap) "
        "| seconds | peak MiB |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        head = f"| {r['size']} | {r['uavs']} | {r.get('free_cells', '')} | {r['planner']} |"
        if r.get("error"):
            why = "refused: model too large for CP-SAT" if "too large" in str(r["error"]) else str(r["error"])
            lines.append(f"{head} {why} | | | |")
            continue
        total = f"{r['total_actions']} ({r['bound_total']}, {100 * float(r['gap_total']):.1f}%)"
        makespan = f"{r['cycles']} ({r['bound_makespan']}, {100 * float(r['gap_makespan']):.1f}%)"
        lines.append(f"{head} {total} | {makespan} | {float(r['seconds']):.2f} | {float(r['peak_mib']):.1f} |")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], path: Path) -> None:
    """Gap to the bound and seconds against free cells, one line per planner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (gap_ax, time_ax) = plt.subplots(1, 2, figsize=(10, 4))
    for planner in PLANNERS:
        mine = [r for r in rows if r["planner"] == planner and not r.get("error")]
        cells = [r["free_cells"] for r in mine]
        gap_ax.plot(cells, [100 * r["gap_total"] for r in mine], marker="o", label=planner)
        time_ax.plot(cells, [r["seconds"] for r in mine], marker="o", label=planner)
    for ax, label in ((gap_ax, "gap to the lower bound, total actions (%)"), (time_ax, "seconds")):
        ax.set_xscale("log")
        ax.set_xlabel("free cells")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    time_ax.set_yscale("log")
    gap_ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    size, uavs, planner, limit = json.loads(sys.argv[1])
    print(json.dumps(one_plan(size, uavs, planner, limit)))
