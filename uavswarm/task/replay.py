"""Replaying recorded flight plans in :class:`~uavswarm.task.env.CoverageEnv`.

A plan is one list of action codes per UAV in cycle order, as stored in ``results.json`` and
``plan.json``: ``actions[i][k]`` is UAV ``i``'s action in cycle ``k``. Only actions actually taken
are listed, so when coverage completes mid-cycle the UAVs after the completing one have one entry
fewer, and the lengths add up to the plan's total actions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from uavswarm.errors import UavswarmError
from uavswarm.task.env import CoverageEnv
from uavswarm.task.maps import Map


@dataclass(frozen=True)
class ReplayResult:
    """What a plan does when flown in the environment."""

    total_actions: int
    cycles: int
    covered: bool
    coverage: float
    invalid_actions: int


def replay(layout: Map, actions: Sequence[Sequence[int]], **env_options) -> ReplayResult:
    """Fly ``actions`` on ``layout`` (with its starts) and report the paper's figures.

    ``env_options`` go to :class:`CoverageEnv` (``max_cycles`` defaults to the plan's length).
    """
    n = len(layout.starts)
    if len(actions) != n:
        raise UavswarmError(f"the plan has {len(actions)} action lists for {n} UAV(s)")
    codes = 5 if env_options.get("hover") else 4
    for i, flight in enumerate(actions):
        for k, code in enumerate(flight):
            if isinstance(code, bool) or not isinstance(code, int) or not 0 <= code < codes:
                raise UavswarmError(
                    f"UAV {i}, step {k}: action {code!r} is not a move (0 north, 1 east, 2 south, 3 west"
                    f"{', 4 hover' if codes == 5 else ''})"
                )
    cycles = max((len(a) for a in actions), default=0)
    env_options.setdefault("max_cycles", max(cycles, 1))
    env = CoverageEnv(layout.grid, n, (1,), starts=layout.starts, **env_options)
    td = env.reset()
    for k in range(cycles):
        if td["done"].item():
            raise UavswarmError(f"the plan goes on after the episode ended (cycle {k})")
        step = [a[k] if k < len(a) else 0 for a in actions]
        td.set(("agents", "action"), torch.tensor([step]))
        td = env.step(td)["next"]
        acted = td["agents", "acted"][0].tolist()
        listed = [k < len(a) for a in actions]
        if acted != listed:
            raise UavswarmError(f"cycle {k}: the plan lists actions for UAVs {listed} but {acted} acted")
    return ReplayResult(
        total_actions=int(td["total_actions"].item()),
        cycles=int(td["cycles"].item()),
        covered=bool(td["terminated"].item()),
        coverage=float(td["coverage"].item()),
        invalid_actions=int(td["invalid_actions"].item()),
    )
