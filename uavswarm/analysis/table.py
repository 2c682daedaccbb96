"""The results table of a sweep: one row per (map, UAVs, mode, model), beside the planners.

:func:`build_rows` pools the finished runs of each configuration (several directories may hold
different seeds of one configuration, never different settings); :func:`planner_yardsticks`
gathers, per map and swarm size, the optimum and the best classical planner from ``plan.json``
files; :func:`table_records` flattens both into the rows of ``table.csv``.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavswarm.analysis.sweep import JobKey, Run, sort_key
from uavswarm.errors import UavswarmError
from uavswarm.planners.core import Plan
from uavswarm.results import best_total, config_differences, eval_total, mean_std
from uavswarm.task.maps import Map

# the exact planner of ``python -m uavswarm.plan`` (conf/planner/optimal.yaml): its plans give the
# optimum; every other planner is a heuristic, the yardstick a learned policy should at least match
EXACT_PLANNERS = frozenset({"optimal"})
# settings that do not change what a run computes; runs differing only here may be pooled
IGNORED_SETTINGS = ("seeds", "device", "threads")

TABLE_COLUMNS = [
    "map",
    "uavs",
    "mode",
    "model",
    "n_seeds",
    "best_mean",
    "best_std",
    "best_completed",
    "eval_mean",
    "eval_std",
    "eval_covered",
    "episodes",
    "max_cycles",
    "optimum",
    "lower_bound",
    "best_planner",
    "best_planner_actions",
    "best_ratio",
    "eval_ratio",
    "best_planner_ratio",
    "dirs",
]


METRICS = {"best": "best total actions", "eval": "greedy total actions"}


def config_label(key: JobKey) -> str:
    """A configuration within one map and swarm size, as the statistics name it."""
    return f"{key.model} {key.mode}"


@dataclass
class SeedRun:
    """One seed of a run: its entry of ``runs`` in ``results.json`` (:mod:`uavswarm.results`)."""

    record: dict

    @property
    def seed(self) -> int:
        return int(self.record["seed"])

    @property
    def best(self) -> dict | None:
        """The best covering training episode (``episode``, ``total_actions``, ``actions``), or None."""
        return self.record["best"]

    @property
    def episodes(self) -> list[dict]:
        """The training episodes' records, in order."""
        return self.record["episodes"]


@dataclass
class Row:
    """All seeds of one configuration."""

    key: JobKey
    layout: Map
    settings: dict[str, Any]
    dirs: list[Path] = field(default_factory=list)
    seeds: list[SeedRun] = field(default_factory=list)

    @property
    def best_values(self) -> list[int]:
        """Best total actions of the seeds that completed an episode (the paper's figure)."""
        return [t for t in (best_total(s.record) for s in self.seeds) if t is not None]

    @property
    def eval_values(self) -> list[int]:
        """Total actions of the greedy rollouts that covered the map."""
        return [t for t in (eval_total(s.record) for s in self.seeds) if t is not None]

    @property
    def best_seed(self) -> SeedRun | None:
        """The seed with the lowest best total actions (the lowest seed on ties)."""
        done = [s for s in self.seeds if s.best is not None]
        return min(done, key=lambda s: (best_total(s.record), s.seed)) if done else None

    @property
    def episodes(self) -> int:
        return int(self.settings.get("episodes", 0))

    @property
    def max_cycles(self) -> int:
        return int(self.settings.get("max_cycles", 0))


def metric_values(row: Row, metric: str) -> list[int]:
    """The per-seed values of ``metric`` (a key of :data:`METRICS`) in ``row``."""
    return row.best_values if metric == "best" else row.eval_values


def _layout(results: dict) -> Map:
    m = results["map"]
    return Map(name=str(m["name"]), grid=list(m["grid"]), starts=[tuple(s) for s in m["starts"]])


def _settings(results: dict) -> dict[str, Any]:
    return {k: v for k, v in results["config"].items() if k not in IGNORED_SETTINGS}


def build_rows(runs: list[Run]) -> list[Row]:
    """Pool the runs of each configuration into one row, in table order.

    Raises :class:`UavswarmError` when two runs of one configuration differ in a setting (their
    seeds are not samples of one distribution) or share a seed (the same run twice).
    """
    rows: dict[JobKey, Row] = {}
    for run in runs:
        key, settings = run.key, _settings(run.results)
        row = rows.get(key)
        if row is None:
            row = rows[key] = Row(key, _layout(run.results), settings)
        else:
            diff = [f"{k} {va!r} vs {vb!r}" for k, va, vb in config_differences(row.settings, settings)]
            if diff:
                raise UavswarmError(
                    f"runs of {key.label} with different settings in {row.dirs[0]} and {run.path} "
                    f"({'; '.join(diff[:3])}): report them from separate directories"
                )
            seen = {s.seed for s in row.seeds}
            twice = sorted(seen & {int(r["seed"]) for r in run.results["runs"]})
            if twice:
                raise UavswarmError(
                    f"seed(s) {twice} of {key.label} appear both in {row.dirs[0]} and in {run.path}: "
                    "keep one copy of each run"
                )
        row.dirs.append(run.path)
        row.seeds += [SeedRun(r) for r in run.results["runs"]]
    for row in rows.values():
        row.seeds.sort(key=lambda s: s.seed)
    return [rows[k] for k in sorted(rows, key=sort_key)]


@dataclass
class Yardstick:
    """What classical planners achieved on one map with one swarm size."""

    optimum: int | None = None  # total actions of a plan proven optimal
    optimum_plan: Plan | None = None
    lower_bound: float | None = None  # the best lower bound any planner reported
    best: Plan | None = None  # the best covering plan of a heuristic (any planner but the exact one)

    def ratio(self, value: float | None) -> float | None:
        """``value / optimum``, or None without both."""
        if value is None or not self.optimum:
            return None
        return value / self.optimum


def planner_yardsticks(
    plans: Mapping[Path, Plan], rows: list[Row]
) -> tuple[dict[tuple[str, int], Yardstick], list[str]]:
    """Per ``(map name, UAVs)`` of the rows: the optimum and the best heuristic plan.

    ``plans`` maps each ``plan.json`` to its plan (as :func:`uavswarm.analysis.sweep.scan` finds
    them). A plan matches a row by map name and number of UAVs (its starts). A plan whose grid or
    starts differ from the runs' map of that name is not comparable: it is left out and named in
    the returned notes. Only plans whose ``objective`` is ``total_actions`` prove an optimum or
    a lower bound of the paper's metric (a makespan-optimal plan is just a plan here); a covering
    plan counts as optimal when its planner says so or when its total reaches the best bound.
    The best planner is the best covering plan of a heuristic (every planner but the exact one).
    """
    layouts = {(r.key.map, r.key.uavs): r.layout for r in rows}
    matched: dict[tuple[str, int], list[Plan]] = defaultdict(list)
    notes = []
    for path, plan in plans.items():
        where = (plan.map.name, len(plan.map.starts))
        layout = layouts.get(where)
        if layout is None:
            continue  # a planner run for a map or swarm size the sweep has no runs of
        if list(plan.map.grid) != list(layout.grid) or [tuple(s) for s in plan.map.starts] != list(layout.starts):
            notes.append(f"{path}: its map {plan.map.name!r} differs from the runs' map of that name; left out")
            continue
        matched[where].append(plan)
    out = {}
    for where, group in matched.items():
        y = Yardstick()
        on_total = [p for p in group if p.objective == "total_actions"]
        bounds = [p.bound for p in on_total if p.bound is not None]
        y.lower_bound = float(max(bounds)) if bounds else None
        covering = [p for p in group if p.covered and p.total_actions is not None]
        proven = [
            p
            for p in covering
            if p.objective == "total_actions"
            and (p.optimal or (y.lower_bound is not None and p.total_actions <= y.lower_bound))
        ]
        if proven:
            # name the exact planner before a heuristic whose plan happens to meet the bound
            y.optimum_plan = min(proven, key=lambda p: (p.total_actions, p.planner not in EXACT_PLANNERS, p.planner))
            y.optimum = y.optimum_plan.total_actions
        # a heuristic may meet the bound and call its plan optimal: it is still a heuristic
        heuristic = [p for p in covering if p.planner not in EXACT_PLANNERS]
        if heuristic:
            y.best = min(heuristic, key=lambda p: (p.total_actions, p.planner))
        out[where] = y
    return out, notes


def _num(value: float | None) -> float | int | str:
    return "" if value is None else value


def table_records(rows: list[Row], yardsticks: dict[tuple[str, int], Yardstick], root: Path) -> list[dict]:
    """The rows of ``table.csv`` (columns :data:`TABLE_COLUMNS`; empty cells for missing values)."""
    records = []
    for row in rows:
        best, greedy = mean_std(row.best_values), mean_std(row.eval_values)
        y = yardsticks.get((row.key.map, row.key.uavs), Yardstick())
        best_planner = y.best.total_actions if y.best else None
        records.append(
            {
                "map": row.key.map,
                "uavs": row.key.uavs,
                "mode": row.key.mode,
                "model": row.key.model,
                "n_seeds": len(row.seeds),
                "best_mean": _num(best["mean"]),
                "best_std": _num(best["std"]),
                "best_completed": best["n"],
                "eval_mean": _num(greedy["mean"]),
                "eval_std": _num(greedy["std"]),
                "eval_covered": greedy["n"],
                "episodes": row.episodes,
                "max_cycles": row.max_cycles,
                "optimum": _num(y.optimum),
                "lower_bound": _num(y.lower_bound),
                "best_planner": y.best.planner if y.best else "",
                "best_planner_actions": _num(best_planner),
                "best_ratio": _num(y.ratio(best["mean"])),
                "eval_ratio": _num(y.ratio(greedy["mean"])),
                "best_planner_ratio": _num(y.ratio(best_planner)),
                "dirs": ";".join(_relative(d, root) for d in row.dirs),
            }
        )
    return records


def _relative(path: Path, root: Path) -> str:
    try:
        return str(path.resolve().relative_to(root.resolve())) or "."
    except ValueError:
        return str(path)
