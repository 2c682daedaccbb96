"""The ``plan.json`` schema in one place: write, read, and load every plan under a directory.

```
{"map": {"name", "grid", "starts"}, "planner", "objective",
 "total_actions", "cycles", "sum_path_lengths", "invalid_actions", "covered",
 "optimal", "bound", "seconds", "actions": [[action codes of UAV 0], [UAV 1], ...],
 "gap", "details": {...}}
```

``gap`` is ``value / bound - 1`` of the objective's value (null without a positive bound or
coverage): how far above the optimum the plan may be; a reader recomputes it.

``details`` (optional) holds a planner's own figures as JSON scalars, e.g. ``planner=policy``'s
``fallback_moves``.

``optimal`` and ``bound`` refer to ``objective`` (``total_actions``, ``makespan`` for cycles, or
``sum_of_lengths`` for ``sum_path_lengths``); ``actions`` is the format replayed by
:func:`uavswarm.task.replay.replay`. :class:`~uavswarm.planners.core.Plan` documents every figure.

A file is trusted only once its actions have been flown again on its map
(:func:`uavswarm.planners.check.fly_actions`, torch-free) and give exactly the figures it claims;
the figures are non-negative JSON integers (``bound`` may be null), ``seconds`` a finite number.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from uavswarm.errors import UavswarmError
from uavswarm.planners.check import Flown, fly_actions
from uavswarm.planners.core import Plan
from uavswarm.planners.flight import OBJECTIVES
from uavswarm.results import write_json_atomic
from uavswarm.task.maps import MOVES, make_map

PLAN_FILE = "plan.json"
FIGURES = ("total_actions", "cycles", "sum_path_lengths", "invalid_actions", "covered", "optimal", "bound", "seconds")
# the figures a replay recomputes, each compared with the file's claim
REPLAYED = ("total_actions", "cycles", "sum_path_lengths", "invalid_actions", "covered")
COUNTS = ("total_actions", "cycles", "sum_path_lengths", "invalid_actions")

__all__ = [
    "FIGURES",
    "PLAN_FILE",
    "Flown",
    "PlanFileError",
    "fly_actions",
    "load_plans",
    "plan_from_dict",
    "plan_to_dict",
    "read_plan",
    "write_plan",
]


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
        "gap": plan.gap,
        **({"details": dict(plan.details)} if plan.details else {}),
    }


def _show(value: Any) -> str:
    """A value as JSON spells it (``-1``, ``"12"``, ``NaN``, ``true``), shortened."""
    text = json.dumps(value) if isinstance(value, int | float | str | bool | None) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _is_count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _check_figures(data: dict, n_uavs: int) -> str | None:
    """The first problem with the file's figures and actions (types and ranges), or None."""
    for key in ("planner", "objective"):
        if not isinstance(data[key], str) or not data[key]:
            return f"{key} must be a non-empty string, got {_show(data[key])}"
    if data["objective"] not in OBJECTIVES:
        return f"objective must be one of {', '.join(OBJECTIVES)}, got {_show(data['objective'])}"
    for key in COUNTS:
        if not _is_count(data[key]):
            return f"{key} must be a non-negative integer, got {_show(data[key])}"
    if data["bound"] is not None and not _is_count(data["bound"]):
        return f"bound must be a non-negative integer or null, got {_show(data['bound'])}"
    for key in ("covered", "optimal"):
        if not isinstance(data[key], bool):
            return f"{key} must be true or false, got {_show(data[key])}"
    details = data.get("details", {})
    if not isinstance(details, dict) or not all(
        isinstance(k, str) and (v is None or isinstance(v, str | int | float | bool)) for k, v in details.items()
    ):
        return f"details must be an object of plain values, got {_show(details)}"
    seconds = data["seconds"]
    if isinstance(seconds, bool) or not isinstance(seconds, int | float) or not math.isfinite(seconds) or seconds < 0:
        return f"seconds must be a finite non-negative number, got {_show(seconds)}"
    actions = data["actions"]
    if not isinstance(actions, list) or len(actions) != n_uavs:
        got = f"{len(actions)} list(s)" if isinstance(actions, list) else _show(actions)
        return f"actions must hold one list per UAV ({n_uavs}), got {got}"
    for i, moves in enumerate(actions):
        if not isinstance(moves, list):
            return f"actions[{i}] must be a list of action codes, got {_show(moves)}"
        for k, a in enumerate(moves):
            if not _is_count(a) or a >= len(MOVES):
                return f"actions[{i}][{k}] must be an action code 0..{len(MOVES) - 1}, got {_show(a)}"
    return None


def _check_claims(data: dict, flown: Flown) -> str | None:
    """The first figure the replay contradicts, or a claim the figures contradict; None if all hold."""
    for key in REPLAYED:
        if getattr(flown, key) != data[key]:
            return f"its actions replay to {key} {_show(getattr(flown, key))}, not the {_show(data[key])} it claims"
    if data["optimal"] and not data["covered"]:
        return "it claims optimal but does not cover the map"
    value = data[OBJECTIVES[data["objective"]]]
    if data["covered"] and data["bound"] is not None and data["bound"] > value:
        return f"its bound {data['bound']} exceeds its own {data['objective']} {value}: not a lower bound"
    return None


def plan_from_dict(data: dict, source: str = "plan") -> Plan:
    """The :class:`Plan` of a JSON form, once its map, figures and actions check out.

    The map is validated again, every figure must have its type and range, and the actions,
    flown again on the map, must give exactly the claimed total actions, cycles, sum of path
    lengths, invalid actions and coverage.

    Raises:
        PlanFileError: a key is missing, the map is not a valid map, a figure is of the wrong
            type or out of range (NaN, infinite, negative, fractional), or the actions do not
            replay to the claimed figures.
    """
    if not isinstance(data, dict):
        raise PlanFileError(source, "not a plan file (not a JSON object)")
    missing = [key for key in ("map", "planner", "objective", *FIGURES, "actions") if key not in data]
    if missing:
        raise PlanFileError(source, f"not a plan file (missing {', '.join(missing)})")
    layout = data["map"]
    if not isinstance(layout, dict) or not all(key in layout for key in ("name", "grid", "starts")):
        raise PlanFileError(source, "not a plan file (its map needs name, grid and starts)")
    if not isinstance(layout["starts"], list) or not layout["starts"]:
        raise PlanFileError(
            source, f"not a plan file (bad map: starts must be a list of cells, got {_show(layout['starts'])})"
        )
    try:
        plan_map = make_map(layout["name"], layout["grid"], len(layout["starts"]), layout["starts"])
    except (UavswarmError, TypeError) as error:  # TypeError: a grid or starts of the wrong JSON type
        raise PlanFileError(source, f"not a plan file (bad map: {error})") from None
    problem = _check_figures(data, len(plan_map.starts))
    if problem is None:
        try:
            problem = _check_claims(data, fly_actions(plan_map, data["actions"]))
        except UavswarmError as error:  # the actions are not one episode's lock-step cycles
            problem = f"its actions do not replay: {error}"
    if problem is not None:
        raise PlanFileError(source, problem)
    return Plan(
        map=plan_map,
        planner=data["planner"],
        objective=data["objective"],
        actions=data["actions"],
        **{key: data[key] for key in FIGURES},
        details=dict(data.get("details", {})),
    )


def write_plan(directory: str | Path, plan: Plan) -> Path:
    """Write ``directory/plan.json`` atomically (a crash never leaves half a file)."""
    return write_json_atomic(Path(directory) / PLAN_FILE, plan_to_dict(plan))


def read_plan(path: str | Path) -> Plan:
    """Read a ``plan.json`` (or the one inside a run directory) and check it (:func:`plan_from_dict`).

    Raises:
        PlanFileError: the file cannot be read, is not JSON, is not a plan, or its actions do
            not replay to its figures.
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
