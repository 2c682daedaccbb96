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


class PlanFileError(UavswarmError):
    """A ``plan.json`` that cannot be read or is not a plan; ``reason`` says why, without the source."""

    def __init__(self, source: str, reason: str):
        super().__init__(f"{source}: {reason}")
        self.reason = reason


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
    """The :class:`Plan` of a JSON form (its map validated again).

    Raises:
        PlanFileError: a key is missing or the map is not a valid map.
    """
    if not isinstance(data, dict):
        raise PlanFileError(source, "not a plan file (not a JSON object)")
    missing = [key for key in ("map", "planner", "objective", *FIGURES, "actions") if key not in data]
    if missing:
        raise PlanFileError(source, f"not a plan file (missing {', '.join(missing)})")
    layout = data["map"]
    if not isinstance(layout, dict) or not all(key in layout for key in ("name", "grid", "starts")):
        raise PlanFileError(source, "not a plan file (its map needs name, grid and starts)")
    try:
        plan_map = make_map(layout["name"], layout["grid"], len(layout["starts"]), layout["starts"])
    except (UavswarmError, TypeError) as error:  # TypeError: a grid or starts of the wrong JSON type
        raise PlanFileError(source, f"not a plan file (bad map: {error})") from None
    return Plan(
        map=plan_map,
        planner=data["planner"],
        objective=data["objective"],
        actions=data["actions"],
        **{key: data[key] for key in FIGURES},
    )


def write_plan(directory: str | Path, plan: Plan) -> Path:
    """Write ``directory/plan.json`` atomically (a crash never leaves half a file)."""
    return write_json_atomic(Path(directory) / PLAN_FILE, plan_to_dict(plan))


def read_plan(path: str | Path) -> Plan:
    """Read a ``plan.json`` (or the one inside a run directory).

    Raises:
        PlanFileError: the file cannot be read, is not JSON or is not a plan.
    """
    path = Path(path)
    if path.is_dir():
        path = path / PLAN_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise PlanFileError(str(path), f"cannot read the plan file: {error}") from None
    return plan_from_dict(data, str(path))


def load_plans(directory: str | Path) -> dict[Path, Plan]:
    """Every ``plan.json`` under ``directory`` (a sweep, or all of ``outputs/``), by path."""
    return {path: read_plan(path) for path in sorted(Path(directory).rglob(PLAN_FILE))}
