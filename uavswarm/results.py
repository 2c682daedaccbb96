"""The ``results.json`` schema in one place: build, summarise, write, validate and read.

```
{"config": {...resolved config, "algorithm": the learner's kind...},
 "map": {"name", "grid", "starts", "geo"?: the geo-reference of a map made from a field},
 "runs": [{"seed", "episodes": [{"episode", "total_actions", "cycles", "covered", "coverage",
                                 "invalid_actions", "return", "epsilon", "loss"}, ...],
           "best": {"episode", "total_actions", "actions"} | null,
           "eval": {"total_actions", "covered", "coverage", "actions"}}, ...],
 "summary": {"best_total_actions": {"mean", "std", "n"}, "eval_total_actions": {...}}}
```

``actions[i]`` lists UAV ``i``'s action codes in cycle order (see :mod:`uavswarm.task.replay`).
An episode's ``loss`` is null when it diverged (strict JSON has no NaN).
``std`` is the sample standard deviation (``n - 1`` in the denominator), null below two values.
``eval_total_actions`` summarises the greedy rollouts that covered the map.

:func:`validate_results` checks a parsed file against this schema (and the figures against one
another) and :func:`read_results` never returns a file that fails it. Beside ``results.json`` a
run writes ``timing.json``, ``{"train_seconds", "seeds", "resumed"}`` (older files lack
``resumed``), read by :func:`read_timing`. Every JSON file goes through
:func:`write_json_atomic`: strict JSON (no NaN, no infinity), never half written.

The module is longer than most because the validator checks every field of the schema above
and the figures against one another (totals against cycles, the best episode against the
episodes, the summary against the runs), each with its own one-line message.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uavswarm.errors import UavswarmError

RESULTS_FILE = "results.json"
TIMING_FILE = "timing.json"
N_ACTIONS = 5  # action codes 0 north, 1 east, 2 south, 3 west, 4 hover
EPISODE_KEYS = ("episode", "total_actions", "cycles", "covered", "coverage", "invalid_actions", "return",
                "epsilon", "loss")  # fmt: skip


class ResultsError(UavswarmError, ValueError):
    """A ``results.json`` or ``timing.json`` that cannot be read or breaks its schema.

    The message is one line, ``<path>: <the first problem>``; ``reason`` is the problem alone.
    A ``ValueError`` too, as the ``json.loads`` of a bad file raised before validation.
    """

    def __init__(self, source: str | Path, reason: str):
        super().__init__(f"{source}: {reason}")
        self.source = str(source)
        self.reason = reason


def config_differences(a: dict, b: dict, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """``(dotted key, value in a, value in b)`` for every setting where two config records
    differ, nested mappings compared key by key."""
    out = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += config_differences(va, vb, f"{prefix}{key}.")
        elif va != vb:
            out.append((f"{prefix}{key}", va, vb))
    return out


def mean_std(values: list[float]) -> dict[str, Any]:
    """``{"mean", "std", "n"}`` with the sample standard deviation (null when n < 2)."""
    n = len(values)
    if n == 0:
        return {"mean": None, "std": None, "n": 0}
    mean = sum(values) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else None
    return {"mean": mean, "std": std, "n": n}


def best_episode(episodes: list[dict], plans: dict[int, list[list[int]]]) -> dict | None:
    """The completed episode with the fewest total actions (the earliest on ties), or None."""
    done = [e for e in episodes if e["covered"]]
    if not done:
        return None
    best = min(done, key=lambda e: (e["total_actions"], e["episode"]))
    return {"episode": best["episode"], "total_actions": best["total_actions"], "actions": plans[best["episode"]]}


def best_total(run: dict) -> int | None:
    """Total actions of a seed's best episode (an entry of ``runs``); None when none covered the map."""
    best = run["best"]
    return None if best is None else best["total_actions"]


def eval_total(run: dict) -> int | None:
    """Total actions of a seed's greedy rollout (an entry of ``runs``); None when it did not cover the map."""
    rollout = run["eval"]
    return rollout["total_actions"] if rollout and rollout.get("covered") else None


def summarise(runs: list[dict]) -> dict:
    """Mean and standard deviation over seeds of the best and the greedy total actions."""
    best = [t for t in map(best_total, runs) if t is not None]
    greedy = [t for t in map(eval_total, runs) if t is not None]
    return {"best_total_actions": mean_std(best), "eval_total_actions": mean_std(greedy)}


def make_results(config: dict, layout: dict, runs: list[dict]) -> dict:
    return {"config": config, "map": layout, "runs": runs, "summary": summarise(runs)}


# ---------------------------------------------------------------------------- writing
def _non_finite(data: Any, where: str = "") -> tuple[str, float] | None:
    """Where the first NaN or infinity in ``data`` sits (``runs[0].episodes[3].loss``) and its value."""
    if isinstance(data, float) and not math.isfinite(data):
        return where or "the value", data
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list | tuple) else ()
    for key, value in items:
        found = _non_finite(value, f"{where}[{key}]" if isinstance(key, int) else f"{where}.{key}".lstrip("."))
        if found:
            return found
    return None


def write_json_atomic(path: Path, data: dict) -> Path:
    """Write ``data`` as strict JSON to ``path`` atomically (a crash never leaves half a file).

    Raises:
        UavswarmError: ``data`` holds NaN or an infinity, which JSON cannot represent (nothing
            is written).
    """
    path = Path(path)
    try:
        text = json.dumps(data, indent=1, allow_nan=False)
    except ValueError:  # NaN or infinity: strict JSON has no such number
        found = _non_finite(data)
        if found is None:
            raise
        raise UavswarmError(
            f"{path}: cannot write {found[0]} = {_show(found[1])}: JSON has no NaN or infinity"
        ) from None
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def write_results(directory: str | Path, results: dict) -> Path:
    """Write ``results.json`` atomically."""
    return write_json_atomic(Path(directory) / RESULTS_FILE, results)


# ---------------------------------------------------------------------------- validation
class _SchemaError(Exception):
    """The first problem found in a file (the message, without the file's path)."""


def _show(value: Any) -> str:
    """A value as JSON spells it (``-1``, ``"12"``, ``NaN``, ``true``, ``null``), shortened."""
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _count(value: Any, where: str, positive: bool = False) -> int:
    """A JSON integer >= 0 (> 0 with ``positive``); never a bool or a float."""
    if not _is_int(value) or value < (1 if positive else 0):
        raise _SchemaError(
            f"{where} must be a {'positive' if positive else 'non-negative'} integer, got {_show(value)}"
        )
    return value


def _number(value: Any, where: str, low: float | None = None, high: float | None = None) -> float:
    """A finite JSON number, within ``[low, high]`` where given."""
    if not _is_number(value) or not math.isfinite(value):
        raise _SchemaError(f"{where} must be a finite number, got {_show(value)}")
    if (low is not None and value < low) or (high is not None and value > high):
        span = f"in [{low:g}, {high:g}]" if low is not None and high is not None else f">= {low:g}"
        raise _SchemaError(f"{where} must be a number {span}, got {_show(value)}")
    return value


def _flag(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise _SchemaError(f"{where} must be true or false, got {_show(value)}")
    return value


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise _SchemaError(f"{where} must be a non-empty string, got {_show(value)}")
    return value


def _object(value: Any, where: str, keys: tuple[str, ...]) -> dict:
    """A JSON object holding ``keys`` (others may be present)."""
    if not isinstance(value, dict):
        raise _SchemaError(f"{where} must be an object, got {_show(value)}")
    missing = [k for k in keys if k not in value]
    if missing:
        raise _SchemaError(f"{where} has no {', '.join(repr(k) for k in missing)}")
    return value


def _list(value: Any, where: str, non_empty: bool = False) -> list:
    if not isinstance(value, list):
        raise _SchemaError(f"{where} must be a list, got {_show(value)}")
    if non_empty and not value:
        raise _SchemaError(f"{where} must be a non-empty list, got []")
    return value


def _check_map(layout: Any, uavs: int) -> None:
    _object(layout, "map", ("name", "grid", "starts"))
    _text(layout["name"], "map.name")
    grid = _list(layout["grid"], "map.grid", non_empty=True)
    for r, row in enumerate(grid):
        if not isinstance(row, str) or not row or set(row) - {".", "#"}:
            raise _SchemaError(f"map.grid[{r}] must be a row of '.' and '#', got {_show(row)}")
        if len(row) != len(grid[0]):
            raise _SchemaError(f"map.grid[{r}] has {len(row)} cells, row 0 has {len(grid[0])}")
    starts = _list(layout["starts"], "map.starts")
    if len(starts) != uavs:
        raise _SchemaError(f"map.starts must list one cell per UAV ({uavs}), got {len(starts)}")
    for i, cell in enumerate(starts):
        if not (isinstance(cell, list) and len(cell) == 2 and all(_is_int(v) for v in cell)):
            raise _SchemaError(f"map.starts[{i}] must be a [row, col] pair of integers, got {_show(cell)}")
        r, c = cell
        if not (0 <= r < len(grid) and 0 <= c < len(grid[0]) and grid[r][c] == "."):
            raise _SchemaError(f"map.starts[{i}] {_show(cell)} is not a free cell of map.grid")


def _check_config(config: Any) -> int:
    """The config's keys the analysis reads; returns the number of UAVs."""
    _object(config, "config", ("map", "uavs", "mode", "model"))
    _text(config["map"], "config.map")
    uavs = _count(config["uavs"], "config.uavs", positive=True)
    _text(config["mode"], "config.mode")
    _object(config["model"], "config.model", ("name",))
    _text(config["model"]["name"], "config.model.name")
    for key in ("episodes", "max_cycles"):
        if key in config:
            _count(config[key], f"config.{key}")
    return uavs


def _check_actions(actions: Any, where: str, uavs: int, total: int) -> None:
    """One list of action codes per UAV, in lock-step (the first UAVs at most one action ahead),
    ``total`` actions in all."""
    _list(actions, where)
    if len(actions) != uavs:
        raise _SchemaError(f"{where} must hold one list per UAV ({uavs}), got {len(actions)}")
    for i, moves in enumerate(actions):
        _list(moves, f"{where}[{i}]")
        for k, a in enumerate(moves):
            if not _is_int(a) or not 0 <= a < N_ACTIONS:
                raise _SchemaError(f"{where}[{i}][{k}] must be an action code 0..{N_ACTIONS - 1}, got {_show(a)}")
    lengths = [len(m) for m in actions]
    if any(b > a for a, b in itertools.pairwise(lengths)) or lengths[0] - lengths[-1] > 1:
        raise _SchemaError(f"{where} has {lengths} actions per UAV: not lock-step cycles in UAV order")
    if sum(lengths) != total:
        raise _SchemaError(f"{where} lists {sum(lengths)} actions but total_actions is {total}")


def _check_episode(record: Any, where: str, index: int, uavs: int) -> None:
    _object(record, where, EPISODE_KEYS)
    if _count(record["episode"], f"{where}.episode") != index:
        raise _SchemaError(f"{where}.episode must be {index} (episodes in order), got {_show(record['episode'])}")
    total = _count(record["total_actions"], f"{where}.total_actions")
    cycles = _count(record["cycles"], f"{where}.cycles")
    if not uavs * (cycles - 1) < total <= uavs * cycles:
        raise _SchemaError(f"{where}.total_actions {total} cannot be flown by {uavs} UAV(s) in {cycles} cycle(s)")
    covered = _flag(record["covered"], f"{where}.covered")
    coverage = _number(record["coverage"], f"{where}.coverage", 0.0, 1.0)
    if covered != (coverage == 1.0):
        raise _SchemaError(f"{where}.covered is {_show(covered)} but its coverage is {_show(coverage)}")
    if _count(record["invalid_actions"], f"{where}.invalid_actions") > total:
        raise _SchemaError(f"{where}.invalid_actions {record['invalid_actions']} exceeds its total_actions {total}")
    _number(record["return"], f"{where}.return")
    _number(record["epsilon"], f"{where}.epsilon", 0.0, 1.0)
    if record["loss"] is not None:  # null: the loss diverged (training records it so)
        _number(record["loss"], f"{where}.loss")


def _check_run(run: Any, where: str, uavs: int) -> None:
    _object(run, where, ("seed", "episodes", "best", "eval"))
    _count(run["seed"], f"{where}.seed")
    episodes = _list(run["episodes"], f"{where}.episodes")
    for k, record in enumerate(episodes):
        _check_episode(record, f"{where}.episodes[{k}]", k, uavs)
    covered = [e for e in episodes if e["covered"]]
    best = run["best"]
    if best is None:
        if covered:
            raise _SchemaError(f"{where}.best is null but episode {covered[0]['episode']} covered the map")
    else:
        w = f"{where}.best"
        _object(best, w, ("episode", "total_actions", "actions"))
        episode = _count(best["episode"], f"{w}.episode")
        total = _count(best["total_actions"], f"{w}.total_actions", positive=True)
        _check_actions(best["actions"], f"{w}.actions", uavs, total)
        if episode >= len(episodes) or not episodes[episode]["covered"] or episodes[episode]["total_actions"] != total:
            raise _SchemaError(f"{w} is episode {episode} with {total} total actions, which no covering episode is")
        fewest = min(e["total_actions"] for e in covered)
        if total != fewest:
            raise _SchemaError(f"{w}.total_actions is {total} but a covering episode took {fewest}")
    w = f"{where}.eval"
    rollout = _object(run["eval"], w, ("total_actions", "covered", "coverage", "actions"))
    total = _count(rollout["total_actions"], f"{w}.total_actions")
    covered = _flag(rollout["covered"], f"{w}.covered")
    coverage = _number(rollout["coverage"], f"{w}.coverage", 0.0, 1.0)
    if covered != (coverage == 1.0):
        raise _SchemaError(f"{w}.covered is {_show(covered)} but its coverage is {_show(coverage)}")
    _check_actions(rollout["actions"], f"{w}.actions", uavs, total)


def _check_summary(summary: Any, runs: list[dict]) -> None:
    _object(summary, "summary", ("best_total_actions", "eval_total_actions"))
    expected = summarise(runs)
    for key, want in expected.items():
        w = f"summary.{key}"
        got = _object(summary[key], w, ("mean", "std", "n"))
        _count(got["n"], f"{w}.n")
        for part in ("mean", "std"):
            if got[part] is not None:
                _number(got[part], f"{w}.{part}", 0.0)
        for part in ("n", "mean", "std"):
            a, b = got[part], want[part]
            if (a is None) != (b is None) or (a is not None and not math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)):
                raise _SchemaError(f"{w}.{part} is {_show(a)} but the runs give {_show(b)}")


def validate_results(data: Any, source: str | Path = RESULTS_FILE) -> dict:
    """Check a parsed ``results.json`` against the schema; return it unchanged.

    Beyond the types (counts are non-negative JSON integers, flags booleans, every number
    finite, coverage and epsilon in [0, 1], action codes 0..4) the figures must agree: each
    episode's total fits its cycles, ``best`` is the covering episode with the fewest actions,
    action lists add up to their totals, seeds are unique and ``summary`` is what the runs give.

    Raises:
        ResultsError: one line, ``<source>: <the first problem>``, e.g.
            ``runs[0].best.total_actions must be a positive integer, got -1``.
    """
    try:
        if not isinstance(data, dict):
            raise _SchemaError(f"not a uavswarm results file (not a JSON object but {_show(data)})")
        missing = [k for k in ("config", "map", "runs", "summary") if k not in data]
        if missing:
            raise _SchemaError(f"not a uavswarm results file (no {', '.join(repr(k) for k in missing)})")
        uavs = _check_config(data["config"])
        _check_map(data["map"], uavs)
        runs = _list(data["runs"], "runs", non_empty=True)
        seen: dict[int, int] = {}
        for i, run in enumerate(runs):
            _check_run(run, f"runs[{i}]", uavs)
            if run["seed"] in seen:
                raise _SchemaError(f"runs[{i}].seed {run['seed']} is also the seed of runs[{seen[run['seed']]}]")
            seen[run["seed"]] = i
        _check_summary(data["summary"], runs)
        found = _non_finite(data)  # anywhere else, the config included
        if found:
            raise _SchemaError(f"{found[0]} is {_show(found[1])}: strict JSON has no NaN or infinity")
    except _SchemaError as problem:
        raise ResultsError(source, str(problem)) from None
    return data


def _load_json(path: Path, what: str) -> Any:
    """Parse ``path`` (NaN and infinity parse, for the validator to name where they sit)."""
    try:
        return json.loads(path.read_text())
    except OSError as error:
        raise ResultsError(path, f"cannot read the {what}: {error.strerror or error}") from None
    except ValueError as error:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise ResultsError(path, f"not valid JSON (truncated or corrupt?): {error}") from None


def _resolve(path: str | Path, name: str) -> Path:
    path = Path(path)
    return path / name if path.is_dir() else path


def read_results(path: str | Path) -> dict:
    """Read and validate a ``results.json`` (or the one inside a run directory).

    Raises:
        ResultsError: the file cannot be read, is not JSON, or fails :func:`validate_results`.
    """
    path = _resolve(path, RESULTS_FILE)
    return validate_results(_load_json(path, "results file"), path)


def validate_timing(data: Any, source: str | Path = TIMING_FILE) -> dict:
    """Check a parsed ``timing.json``; return ``{"train_seconds", "seeds", "resumed"}``, with
    ``resumed`` False for files older than that key.

    Raises:
        ResultsError: one line naming ``source`` and the first problem.
    """
    checks: dict[str, Callable[[Any, str], Any]] = {
        "train_seconds": lambda v, w: _number(v, w, 0.0),
        "seeds": lambda v, w: _count(v, w, positive=True),
    }
    try:
        if not isinstance(data, dict):
            raise _SchemaError(f"not a uavswarm timing file (not a JSON object but {_show(data)})")
        missing = [k for k in checks if k not in data]
        if missing:
            raise _SchemaError(f"not a uavswarm timing file (no {', '.join(repr(k) for k in missing)})")
        timing = {key: check(data[key], key) for key, check in checks.items()}
        timing["resumed"] = _flag(data.get("resumed", False), "resumed")
    except _SchemaError as problem:
        raise ResultsError(source, str(problem)) from None
    return timing


def read_timing(path: str | Path) -> dict:
    """Read and validate a ``timing.json`` (or the one inside a run directory).

    Raises:
        ResultsError: the file cannot be read, is not JSON, or fails :func:`validate_timing`.
    """
    path = _resolve(path, TIMING_FILE)
    return validate_timing(_load_json(path, "timing file"), path)
