"""The ``plan.json`` schema in one place: write, read, and load every plan under a directory.

```
{"map": {"name", "grid", "starts"}, "planner", "objective",
 "total_actions", "cycles", "sum_path_lengths", "invalid_actions", "covered",
 "optimal", "bound", "seconds", "actions": [[action codes of UAV 0], [UAV 1], ...]}
```

``optimal`` and ``bound`` refer to ``objective`` (``total_actions``, ``makespan`` for cycles, or
``sum_of_lengths`` for ``sum_path_lengths``); ``actions`` is the format replayed by
:func:`uavswarm.task.replay.replay`. :class:`~uavswarm.planners.core.Plan` documents every figure.
"""

from __future__ import annotations

import json
from pathlib import Path

from uavswarm.errors import UavswarmError
from uavswarm.planners.core import Plan
from uavswarm.results import write_json_atomic
from uavswarm.task.maps import make_map

PLAN_FILE = "plan.json"
FIGURES = ("total_actions", "cycles", "sum_path_lengths", "invalid_actions", "covered", "optimal", "bound", "seconds")


def plan_to_dict(plan: Plan) -> dict:
    """The JSON form of ``plan``."""
    return {
        "map": plan.map.to_dict(),
        "planner": plan.planner,
        "objective": plan.objective,
        **{key: getattr(plan, key) for key in FIGURES},
        "actions": plan.actions,
    }


def plan_from_dict(data: dict, source: str = "plan") -> Plan:
    """The :class:`Plan` of a JSON form (its map validated again)."""
    missing = [key for key in ("map", "planner", "objective", *FIGURES, "actions") if key not in data]
    if missing:
        raise UavswarmError(f"{source}: not a plan file (missing {', '.join(missing)})")
    layout = data["map"]
    starts = layout["starts"]
    return Plan(
        map=make_map(layout["name"], layout["grid"], len(starts), starts),
        planner=data["planner"],
        objective=data["objective"],
        actions=data["actions"],
        **{key: data[key] for key in FIGURES},
    )


def write_plan(directory: str | Path, plan: Plan) -> Path:
    """Write ``directory/plan.json`` atomically (a crash never leaves half a file)."""
    return write_json_atomic(Path(directory) / PLAN_FILE, plan_to_dict(plan))


def read_plan(path: str | Path) -> Plan:
    """Read a ``plan.json`` (or the one inside a run directory)."""
    path = Path(path)
    if path.is_dir():
        path = path / PLAN_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise UavswarmError(f"cannot read plan file {path}: {error}") from None
    return plan_from_dict(data, str(path))


def load_plans(directory: str | Path) -> dict[Path, Plan]:
    """Every ``plan.json`` under ``directory`` (a sweep, or all of ``outputs/``), by path."""
    return {path: read_plan(path) for path in sorted(Path(directory).rglob(PLAN_FILE))}
