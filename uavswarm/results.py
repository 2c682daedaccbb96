"""The ``results.json`` schema in one place: build, summarise, write and read.

```
{"config": {...resolved config...},
 "map": {"name", "grid", "starts"},
 "runs": [{"seed", "episodes": [{"episode", "total_actions", "cycles", "covered", "coverage",
                                 "invalid_actions", "return", "epsilon", "loss"}, ...],
           "best": {"episode", "total_actions", "actions"} | null,
           "eval": {"total_actions", "covered", "coverage", "actions"}}, ...],
 "summary": {"best_total_actions": {"mean", "std", "n"}, "eval_total_actions": {...}}}
```

``actions[i]`` lists UAV ``i``'s action codes in cycle order (see :mod:`uavswarm.task.replay`).
``std`` is the sample standard deviation (``n - 1`` in the denominator), null below two values.
``eval_total_actions`` summarises the greedy rollouts that covered the map.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

RESULTS_FILE = "results.json"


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


def write_json_atomic(path: Path, data: dict) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (a crash never leaves half a file)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)
    return path


def write_results(directory: str | Path, results: dict) -> Path:
    """Write ``results.json`` atomically."""
    return write_json_atomic(Path(directory) / RESULTS_FILE, results)


def read_results(path: str | Path) -> dict:
    """Read a ``results.json`` (or the one inside a run directory)."""
    path = Path(path)
    if path.is_dir():
        path = path / RESULTS_FILE
    return json.loads(path.read_text())
