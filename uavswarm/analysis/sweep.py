"""The paper's experiment grid and what a sweep directory holds.

The grid (``conf/sweep/paper.yaml``, run with ``python -m uavswarm.train -m +sweep=paper``):
map in 5x5..9x9, 1-3 UAVs, local and global networks, the proposed and the contrast model, 5 seeds
per job. With one UAV the two modes are the same system (the "baseline"), so it runs once per
model, as ``mode=local``: 5 maps x 2 models x (1 + 2 x 2) swarms = 50 jobs.

:func:`scan` walks a directory of ``uavswarm.train`` runs (any depth: a multirun sweep, a tree
of single runs, or a mix) and returns the finished runs, the job directories without
``results.json`` (still running, failed or killed), the files it could not read, and the
``plan.json`` files of classical planners found anywhere beneath.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from uavswarm.results import RESULTS_FILE
from uavswarm.task.maps import PAPER_MAPS

PAPER_UAVS = (1, 2, 3)
MODES = ("local", "global")
PAPER_MODELS = ("proposed", "puente2022")
PLAN_FILE = "plan.json"
PLAN_KEYS = ("map", "planner", "total_actions", "covered")


class JobKey(NamedTuple):
    """What a row of the results table is about."""

    map: str
    uavs: int
    mode: str
    model: str

    @property
    def label(self) -> str:
        """The job's directory name in a sweep (``hydra.sweep.subdir`` of ``conf/config.yaml``)."""
        return f"{self.map}_{self.uavs}uav_{self.mode}_{self.model}"


def paper_grid() -> list[JobKey]:
    """The 50 jobs of the paper's grid, in table order."""
    return [
        JobKey(m, n, mode, model)
        for m in PAPER_MAPS
        for n in PAPER_UAVS
        for mode in (MODES[:1] if n == 1 else MODES)  # 1 UAV: local == global, run once
        for model in PAPER_MODELS
    ]


def sort_key(key: JobKey) -> tuple:
    """Table order: the paper's maps, models and modes first, anything else after, alphabetically."""

    def rank(value: str, known: tuple[str, ...]) -> tuple[int, str]:
        return (known.index(value), "") if value in known else (len(known), value)

    return (rank(key.map, PAPER_MAPS), key.uavs, rank(key.model, PAPER_MODELS), rank(key.mode, MODES))


@dataclass
class Run:
    """One finished ``uavswarm.train`` job: its directory and its ``results.json``."""

    path: Path
    results: dict[str, Any]

    @property
    def key(self) -> JobKey:
        c = self.results["config"]
        return JobKey(str(c["map"]), int(c["uavs"]), str(c["mode"]), str(c["model"]["name"]))


@dataclass
class Plan:
    """One classical planner's output (``plan.json``, written by ``python -m uavswarm.plan``)."""

    path: Path
    map_name: str
    grid: list[str]
    starts: list[list[int]]
    planner: str
    objective: str  # what ``optimal`` and ``bound`` are about: total_actions, makespan, sum_of_lengths
    total_actions: int | None
    covered: bool
    optimal: bool
    bound: float | None
    actions: list[list[int]] | None

    @property
    def uavs(self) -> int:
        return len(self.starts)


@dataclass
class Scan:
    """Everything :func:`scan` found under a directory."""

    runs: list[Run] = field(default_factory=list)
    incomplete: list[tuple[Path, JobKey | None]] = field(default_factory=list)
    unreadable: list[tuple[Path, str]] = field(default_factory=list)
    plans: list[Plan] = field(default_factory=list)


def _check_results(results: Any) -> None:
    if not isinstance(results, dict) or not isinstance(results.get("runs"), list):
        raise ValueError("no 'runs' list")
    c = results.get("config")
    if not isinstance(c, dict) or not all(k in c for k in ("map", "uavs", "mode", "model")):
        raise ValueError("no 'config' with map, uavs, mode and model")
    for run in results["runs"]:
        if not isinstance(run, dict) or not all(k in run for k in ("seed", "episodes", "best", "eval")):
            raise ValueError("a run without seed, episodes, best and eval")


def _job_key_from_hydra(job_dir: Path) -> JobKey | None:
    """The configuration of an unfinished job, from the config Hydra saved when it started."""
    try:
        c = yaml.safe_load((job_dir / ".hydra" / "config.yaml").read_text())
        return JobKey(str(c["map"]["name"]), int(c["uavs"]), str(c["mode"]["name"]), str(c["model"]["name"]))
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return None


def _read_plan(path: Path) -> Plan:
    data = json.loads(path.read_text())
    if not isinstance(data, dict) or not all(k in data for k in PLAN_KEYS):
        raise ValueError(f"needs the keys {', '.join(PLAN_KEYS)}")
    layout = data["map"]
    if not isinstance(layout, dict) or not all(k in layout for k in ("name", "grid", "starts")):
        raise ValueError("'map' needs name, grid and starts")
    total = data["total_actions"]
    bound = data.get("bound")
    return Plan(
        path=path,
        map_name=str(layout["name"]),
        grid=list(layout["grid"]),
        starts=[list(s) for s in layout["starts"]],
        planner=str(data["planner"]),
        objective=str(data.get("objective") or "total_actions"),
        total_actions=None if total is None else int(total),
        covered=bool(data["covered"]),
        optimal=bool(data.get("optimal", False)),
        bound=None if bound is None else float(bound),
        actions=data.get("actions"),
    )


def scan(directory: Path) -> Scan:
    """Find the runs, unfinished jobs, unreadable files and planner outputs under ``directory``."""
    found = Scan()
    directory = Path(directory)
    for path in sorted(directory.rglob(RESULTS_FILE)):
        try:
            results = json.loads(path.read_text())
            _check_results(results)
        except (OSError, ValueError, TypeError, KeyError) as error:  # JSONDecodeError is a ValueError
            found.unreadable.append((path, f"not a uavswarm results file ({error})"))
            continue
        found.runs.append(Run(path.parent, results))
    # every Hydra job directory holds .hydra/; one without results.json has not finished
    for hydra_dir in sorted(directory.rglob(".hydra")):
        job_dir = hydra_dir.parent
        if hydra_dir.is_dir() and not (job_dir / RESULTS_FILE).exists():
            found.incomplete.append((job_dir, _job_key_from_hydra(job_dir)))
    for path in sorted(directory.rglob(PLAN_FILE)):
        try:
            found.plans.append(_read_plan(path))
        except (OSError, ValueError, TypeError, KeyError) as error:
            found.unreadable.append((path, f"not a planner output ({error})"))
    return found
