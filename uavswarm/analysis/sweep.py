"""The paper's experiment grid and what a sweep directory holds.

The grid (``conf/sweep/paper.yaml``, run with ``python -m uavswarm.train -m +sweep=paper``):
map in 5x5..9x9, 1-3 UAVs, local and global networks, the proposed and the contrast model, 5 seeds
per job. With one UAV the two modes are the same system (the "baseline"), so it runs once per
model, as ``mode=local``: 5 maps x 2 models x (1 + 2 x 2) swarms = 50 jobs.

:func:`scan` walks a directory of ``uavswarm.train`` runs (any depth: a multirun sweep, a tree
of single runs, or a mix) and returns the finished runs, the job directories without
``results.json`` (still running, failed or killed), the files it skipped and why, and the
``plan.json`` files of classical planners found anywhere beneath. Nothing is trusted unread: a
``results.json`` counts only once :func:`uavswarm.results.read_results` has validated it, a
``plan.json`` only once :func:`uavswarm.planners.plan_file.read_plan` (the one reader of that
format) has flown its actions again and found exactly its figures; any other file is skipped,
with its path and the first problem, for the report to list.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from uavswarm.planners.core import Plan
from uavswarm.planners.plan_file import PLAN_FILE, PlanFileError, read_plan
from uavswarm.results import RESULTS_FILE, ResultsError, read_results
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
        """The job's name: its directory in a sweep (``hydra.sweep.subdir`` of ``conf/config.yaml``)
        is this and the config id."""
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
    skipped: list[tuple[Path, str]] = field(default_factory=list)  # files not trusted: (path, why)
    plans: dict[Path, Plan] = field(default_factory=dict)  # by the path of their plan.json

    def why_no_runs(self) -> str:
        """Why no run was found, in one line: the unfinished jobs and the first skipped results."""
        details = []
        if self.incomplete:
            n = len(self.incomplete)
            details.append(f"{n} unfinished job director{'y' if n == 1 else 'ies'}")
        results = [(p, why) for p, why in self.skipped if p.name == RESULTS_FILE]
        if results:
            path, why = results[0]
            details.append(f"{len(results)} results.json skipped, the first {path}: {why}")
        return "no valid results.json of uavswarm.train" + (f" ({'; '.join(details)})" if details else "")


def _job_key_from_hydra(job_dir: Path) -> JobKey | None:
    """The configuration of an unfinished job, from the config Hydra saved when it started."""
    try:
        c = yaml.safe_load((job_dir / ".hydra" / "config.yaml").read_text())
        return JobKey(str(c["map"]["name"]), int(c["uavs"]), str(c["mode"]["name"]), str(c["model"]["name"]))
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return None


def scan(directory: Path) -> Scan:
    """Find the runs, unfinished jobs, skipped files and planner outputs under ``directory``.

    A ``results.json`` or ``plan.json`` that cannot be read, is truncated, breaks its schema or
    (a plan) does not replay to its figures goes to :attr:`Scan.skipped` with the first problem.
    """
    found = Scan()
    directory = Path(directory)
    for path in sorted(directory.rglob(RESULTS_FILE)):
        try:
            found.runs.append(Run(path.parent, read_results(path)))
        except ResultsError as error:
            found.skipped.append((path, error.reason))
    # every Hydra job directory holds .hydra/; one without results.json has not finished
    for hydra_dir in sorted(directory.rglob(".hydra")):
        job_dir = hydra_dir.parent
        if hydra_dir.is_dir() and not (job_dir / RESULTS_FILE).exists():
            found.incomplete.append((job_dir, _job_key_from_hydra(job_dir)))
    for path in sorted(directory.rglob(PLAN_FILE)):
        try:
            found.plans[path] = read_plan(path)
        except PlanFileError as error:
            found.skipped.append((path, error.reason))
    return found
