"""Flying the generalist: saved weights in, one UAV action at a time, out come the action sequences.

:func:`fly_policy` flies ``B`` rollouts of one map: on a map of up to
:data:`~uavswarm.algorithms.generalist.flight.MAX_FREE_CELLS` free cells one after the other in
:mod:`~uavswarm.algorithms.generalist.flight` (the environment's observations, computed
faster), on a larger one side by side in a :class:`~uavswarm.task.turns.TurnCoverageEnv`;
greedy over the Q-values of the valid moves (``temperature=0``), or drawn from their softmax at
a temperature, one per flight (the plan-time search). The fallback: a UAV that has flown
``stall`` actions without covering a cell is flown, until it covers one, along a shortest path
to the nearest uncovered cell (:meth:`~uavswarm.task.turns.TurnCoverageEnv.shortest_moves`);
such actions are counted. Every rollout therefore covers the map: a fallback move shortens the
way to an uncovered cell.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from uavswarm.algorithms.generalist import flight
from uavswarm.errors import UavswarmError
from uavswarm.task.maps import Map
from uavswarm.task.turns import TurnCoverageEnv

WEIGHTS_FORMAT = 1


@dataclass(frozen=True)
class Rollout:
    """One flight: the actions in the order they were taken (UAV ``t mod n`` takes action ``t``)."""

    actions: list[int]
    fallback_moves: int

    @property
    def total_actions(self) -> int:
        return len(self.actions)


def default_stall(layout: Map) -> int:
    """Actions without a new cell after which the fallback takes a UAV over: a map crossing."""
    return layout.height + layout.width


def flight_budget(layout: Map, stall: int | None = None) -> tuple[int, int]:
    """The fallback's ``stall`` (:func:`default_stall` unless given) and a flight's action
    budget: between two newly covered cells each UAV flies at most ``stall`` actions before the
    fallback takes it over and then at most ``free`` to an uncovered cell (a bound, never
    reached)."""
    stall = default_stall(layout) if stall is None else stall
    return stall, layout.free_cells * len(layout.starts) * (stall + layout.free_cells) + 1


def fly_policy(
    net: torch.nn.Module,
    layout: Map,
    rollouts: int = 1,
    temperature: float | torch.Tensor = 0.0,
    generator: torch.Generator | None = None,
    stall: int | None = None,
    deadline: Callable[[], bool] | None = None,
) -> list[Rollout]:
    """Fly ``rollouts`` flights of ``net`` over ``layout`` (see the module docstring).

    ``deadline()`` true stops the flights still in the air: only those already complete are
    returned (so a search honours its time limit); without it every flight is flown to the end.
    """
    stall, budget = flight_budget(layout, stall)
    n = len(layout.starts)
    if flies_alone(layout):
        return _fly_window(net, layout, rollouts, temperature, generator, stall, budget, deadline)
    env = TurnCoverageEnv(
        lambda k: layout,
        rollouts,
        layout.height,
        layout.width,
        n,
        radius=net.radius,
        max_actions=lambda *_: budget,
    )
    td = env.reset()
    rows = torch.arange(rollouts)
    taken: list[torch.Tensor] = []
    fallback = torch.zeros(rollouts, dtype=torch.long)
    length = torch.full((rollouts,), -1, dtype=torch.long)
    with torch.no_grad():
        for t in range(budget):
            q = net(td["observation"], td["scalars"]).masked_fill(~td["action_mask"], float("-inf"))
            if torch.is_tensor(temperature) or temperature > 0:
                scale = torch.as_tensor(temperature, dtype=q.dtype).reshape(-1, 1)
                action = torch.multinomial(torch.softmax(q / scale, -1), 1, generator=generator)[:, 0]
            else:
                action = q.argmax(-1)
            stalled = env.streak[rows, env.turn] >= stall
            if stalled.any():
                action = torch.where(stalled, env.shortest_moves(), action)
                fallback += (stalled & (length < 0)).long()
            taken.append(action)
            td = env.step(td.set("action", action))["next"]
            ended = td["terminated"][:, 0] & (length < 0)
            length[ended] = t + 1
            if (length >= 0).all() or (deadline is not None and deadline()):
                break
    if deadline is not None:
        return [Rollout(r.actions, r.fallback_moves) for r in _complete(taken, length, fallback)]
    if (length < 0).any():
        raise UavswarmError(f"{layout.name}: the policy did not cover the map in {budget} actions")
    return _complete(taken, length, fallback)


def flies_alone(layout: Map) -> bool:
    """Whether ``layout``'s flights fly one after the other without the environment."""
    return layout.free_cells <= flight.MAX_FREE_CELLS


def search_alone(
    net: torch.nn.Module,
    layout: Map,
    rollouts: int,
    temperatures: tuple[float, ...],
    generator: torch.Generator,
    deadline: Callable[[], bool],
) -> tuple[Rollout, Rollout, int]:
    """``planner=policy``'s flights where :func:`flies_alone`, all from one distance matrix: the
    greedy flight, then up to ``rollouts`` more, one after another, until ``deadline()``. Even
    ones are drawn whole; odd ones keep the best flight's first ``t`` actions (``t`` uniform
    below its length) and draw the rest. Flight ``i`` draws at temperature
    ``temperatures[(i // 2) mod len]``. The greedy flight, the best flight and the flights flown."""
    window = flight.WindowFlight(layout, net.radius)
    stall, budget = flight_budget(layout)
    flown = flight.fly(net, window, stall, budget)
    if flown is None:
        raise UavswarmError(f"{layout.name}: the policy did not cover the map in {budget} actions")
    greedy = best = Rollout(*flown)
    count = 1
    for i in range(rollouts):
        prefix = None
        if i % 2:
            prefix = best.actions[: int(torch.randint(len(best.actions), (1,), generator=generator))]
        temperature = temperatures[(i // 2) % len(temperatures)]
        done = flight.fly(net, window, stall, budget, temperature, generator, deadline, prefix)
        if done is None:  # the time limit (the budget is never reached)
            break
        count += 1
        if len(done[0]) < best.total_actions:
            best = Rollout(*done)
    return greedy, best, count


def _fly_window(net, layout, rollouts, temperature, generator, stall, budget, deadline) -> list[Rollout]:
    """:func:`fly_policy`'s flights one after the other, without the environment."""
    if torch.is_tensor(temperature):
        temperatures = temperature.reshape(-1).expand(rollouts).tolist()
    else:
        temperatures = [float(temperature)] * rollouts
    window = flight.WindowFlight(layout, net.radius)  # its distance matrix serves every flight
    flights = []
    for temp in temperatures:
        flown = flight.fly(net, window, stall, budget, temp, generator, deadline)
        if flown is None:
            if deadline is not None and deadline():
                break
            raise UavswarmError(f"{layout.name}: the policy did not cover the map in {budget} actions")
        flights.append(Rollout(*flown))
    return flights


def _complete(taken: list[torch.Tensor], length: torch.Tensor, fallback: torch.Tensor) -> list[Rollout]:
    """The flights that covered the map, from the actions taken by all of them."""
    sequence = torch.stack(taken, 1)  # [B, T]
    return [Rollout(sequence[b, : length[b]].tolist(), int(fallback[b])) for b in range(len(length)) if length[b] >= 0]


def save_weights(path: Path, net: torch.nn.Module, info: dict) -> None:
    """Write ``net``'s weights, its settings and ``info`` (plain values) for :func:`load_weights`."""
    tmp = path.with_name(path.name + ".tmp")
    state = {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}
    torch.save(
        {"format": WEIGHTS_FORMAT, "kind": "generalist", "settings": net.settings(), "state": state, **info}, tmp
    )
    tmp.replace(path)


def load_weights(path: str | Path, device: str = "cpu"):
    """The network saved at ``path`` (weights only: a crafted file runs no code), and its info."""
    from uavswarm.algorithms.generalist.net import WindowQNet

    path = Path(path)
    if not path.is_file():
        raise UavswarmError(f"policy checkpoint not found: {path}")
    try:
        saved = torch.load(path, map_location=device, weights_only=True)
    except Exception as error:  # torch raises several kinds for a file that is not a checkpoint
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise UavswarmError(f"{path}: not a readable policy checkpoint ({first[:200]})") from None
    if not isinstance(saved, dict) or saved.get("kind") != "generalist" or saved.get("format") != WEIGHTS_FORMAT:
        raise UavswarmError(f"{path}: not a generalist policy checkpoint of this version of uavswarm")
    try:
        net = WindowQNet(**saved["settings"])
        net.load_state_dict(saved["state"])
    except (KeyError, TypeError, RuntimeError) as error:
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise UavswarmError(f"{path}: incompatible policy checkpoint ({first[:200]})") from None
    net.to(device).eval()
    info = {k: v for k, v in saved.items() if k not in ("format", "kind", "settings", "state")}
    return net, info
