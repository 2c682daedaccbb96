"""The paper's experiment grid and what a sweep directory holds.

The grid (``conf/sweep/paper.yaml``, run with ``python -m uavswarm.train -m +sweep=paper``):
map in 5x5..9x9, 1-3 UAVs, local and global networks, the proposed and the contrast model, 5 seeds
per job. With one UAV the two modes are the same system (the "baseline"), so it runs once per
model, as ``mode=local``: 5 maps x 2 models x (1 + 2 x 2) swarms = 50 jobs.

:func:`scan` walks a directory of ``uavswarm.train`` runs (any depth: a multirun sweep, a tree
of single runs, or a mix) and returns the finished runs, the job directories without
``results.json`` (still running, failed or killed), the files it could not read, and the
``plan.json`` files of classical planners found anywhere beneath (read by
:func:`uavswarm.planners.plan_file.read_plan`, the one reader of that format).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from uavswarm.planners.core import Plan
from uavswarm.planners.plan_file import PLAN_FILE, PlanFileError, read_plan
from uavswarm.results import RESULTS_FILE
from uavswarm.task.maps import PAPER_MAPS

PAPER_UAVS = (1, 2, 3)
MODES = ("local", "global")
PAPER_MODELS = ("proposed", "puente2022")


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
class Scan:
    """Everything :func:`scan` found under a directory."""

    runs: list[Run] = field(default_factory=list)
    incomplete: list[tuple[Path, JobKey | None]] = field(default_factory=list)
    unreadable: list[tuple[Path, str]] = field(default_factory=list)
    plans: dict[Path, Plan] = field(default_factory=dict)  # by the path of their plan.json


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
            found.plans[path] = read_plan(path)
        except PlanFileError as error:
            found.unreadable.append((path, error.reason))
    return found
