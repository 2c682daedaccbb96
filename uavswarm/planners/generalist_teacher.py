"""The generalist's teacher flown by itself: the hand-written rule its margin loss imitates.

``python -m uavswarm.planners.generalist_teacher`` flies :class:`~uavswarm.task.turns.TurnCoverageEnv`'s
``teacher`` move at every step (with ``planner=policy``'s fallback after a stall) and prints, per
set of maps, the mean total actions per free cell and the fallback moves. The teacher sets the
greedy policy's quality (the network flies its flights), so a change of the rule is measured
here first, without a training run. ``--policy CHECKPOINT`` flies that checkpoint's greedy
policy instead (``planner=policy``'s flight), to see how near the trained network gets. Sets:

* ``validation``: the suite's 12 validation maps (which also pick the training's weights);
* ``dev-small``, ``dev-large``: 24 maps each, drawn exactly as the suite's test maps (same sizes,
  shapes, launches, densities and swarm sizes) but from seeds of the training range, so that a
  rule is judged on maps like the test maps without ever seeing one (:func:`development_maps`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import torch

from uavswarm.algorithms.generalist.policy import flight_budget, fly_policy, load_weights
from uavswarm.errors import UavswarmError, exit_on_user_error, one_line_parser_errors
from uavswarm.task.maps import Map
from uavswarm.task.suite import cases, generated_cases, held_out
from uavswarm.task.turns import TurnCoverageEnv

# below TRAINING_SEED_LIMIT: not held out. A training map draws its seed and its whole spec at random,
# so it equals a development map only by a remote chance, which nothing refuses
DEVELOPMENT_SEEDS = 5_000_000
SETS = ("validation", "dev-small", "dev-large")


@dataclass(frozen=True)
class TeacherFlight:
    """The teacher's flight of one map: its actions in turn order and how many were the fallback's."""

    actions: list[int]
    fallback_moves: int


def development_maps(size_class: str, count: int = 24) -> list[Map]:
    """``count`` maps drawn as the suite's ``size_class`` test maps, from seeds
    ``DEVELOPMENT_SEEDS + (0 | 1000) + k``; none equals a suite map (checked)."""
    base = DEVELOPMENT_SEEDS + (0 if size_class == "small" else 1000)
    found = [item.layout() for item in generated_cases("dev", base, {size_class: count})]
    for layout in found:
        if held_out(layout):
            raise UavswarmError(f"{layout.name} equals a suite map")
    return found


def fly_teacher(layout: Map) -> TeacherFlight:
    """The teacher's flight of ``layout``: its move at every step, the fallback's (a shortest path
    to the nearest uncovered cell) for a UAV that has flown ``stall`` actions without a new cell."""
    env = TurnCoverageEnv(lambda k: layout, 1, layout.height, layout.width, len(layout.starts))
    td = env.reset()
    stall, budget = flight_budget(layout)
    actions, fallback = [], 0
    while len(actions) < budget:
        action = td["teacher"]
        if env.streak[0, env.turn[0]] >= stall:
            action, fallback = env.shortest_moves(), fallback + 1
        actions.append(int(action[0]))
        td = env.step(td.set("action", action))["next"]
        if bool(td["terminated"][0, 0]):
            return TeacherFlight(actions, fallback)
    raise UavswarmError(f"{layout.name}: the teacher did not cover the map in {budget} actions")


def maps_of(name: str) -> list[Map]:
    """The maps of one set (see the module docstring)."""
    if name == "validation":
        return [c.layout() for c in cases("validation")]
    if name in ("dev-small", "dev-large"):
        return development_maps(name.removeprefix("dev-"))
    raise UavswarmError(f"--sets: unknown set {name!r} (choose from {', '.join(SETS)})")


def main(argv: list[str] | None = None) -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m uavswarm.planners.generalist_teacher", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--sets", default=",".join(SETS), help="comma-separated: " + ", ".join(SETS))
    parser.add_argument("--policy", metavar="CHECKPOINT", help="fly this generalist checkpoint's greedy policy")
    one_line_parser_errors(parser)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        fly, label = fly_teacher, "teacher"
        if args.policy is not None:
            net, _ = load_weights(args.policy)
            fly, label = (lambda layout: fly_policy(net, layout)[0]), "policy"
        for name in (s.strip() for s in args.sets.split(",")):
            layouts = maps_of(name)
            flights = [fly(layout) for layout in layouts]
            per_cell = sum(len(f.actions) / m.free_cells for f, m in zip(flights, layouts, strict=True)) / len(layouts)
            stalled = sum(f.fallback_moves > 0 for f in flights)
            print(
                f"[{label}] {name:<10} {len(layouts)} maps: {per_cell:.4f} actions per free cell, "
                f"{sum(f.fallback_moves for f in flights)} fallback moves on {stalled} map(s)",
                flush=True,
            )
    except UavswarmError as error:
        exit_on_user_error(error)


if __name__ == "__main__":
    main()
