"""Planner benchmark: every planner on the paper's 15 cases (5 maps x 1, 2, 3 UAVs).

Prints the configuration, then one row per case and planner: total actions, whether the value is
proven optimal (with the proven lower bound where it is not), and the planning time. Figures only.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from importlib import metadata

from uavswarm.errors import UavswarmError
from uavswarm.planners.core import CLASSICAL, make_plan
from uavswarm.task.maps import PAPER_MAPS, load_map

UAVS = (1, 2, 3)
DEFAULT_TIME_LIMIT = 600.0


def bench_planners(args: argparse.Namespace) -> None:
    """Time every planner on the paper's cases; ``args.time_limit`` (seconds per case for the
    optimal planner) is optional."""
    time_limit = float(getattr(args, "time_limit", None) or DEFAULT_TIME_LIMIT)
    try:
        ortools = metadata.version("ortools")
    except metadata.PackageNotFoundError:
        ortools = "not installed"
    print(
        f"[planners] maps={','.join(PAPER_MAPS)} uavs={','.join(map(str, UAVS))} objective=total_actions "
        f"time_limit={time_limit:g}s workers=1 ortools={ortools} cpus={os.cpu_count()} "
        f"python={platform.python_version()}"
    )
    print(f"[planners] {'case':<8} {'planner':<14} {'total_actions':>13} {'optimal':>9} {'seconds':>8}")
    totals = dict.fromkeys(CLASSICAL, 0.0)
    started = time.perf_counter()
    for name in PAPER_MAPS:
        for n in UAVS:
            layout = load_map(name, n)
            case = f"{name}/{n}"
            for planner in CLASSICAL:
                try:
                    plan = make_plan(layout, planner, time_limit=time_limit)
                except UavswarmError as error:  # the optimal planner without OR-Tools
                    print(f"[planners] {case:<8} {planner:<14} skipped: {error}")
                    continue
                proof = "yes" if plan.optimal else f">={plan.bound}"
                print(f"[planners] {case:<8} {planner:<14} {plan.total_actions:>13} {proof:>9} {plan.seconds:>8.2f}")
                totals[planner] += plan.seconds
    for planner, seconds in totals.items():
        print(f"[planners] total {planner:<14} {seconds:8.2f} s")
    print(f"[planners] wall clock {time.perf_counter() - started:.1f} s")
