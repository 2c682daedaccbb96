"""Speed figures: ``python -m uavswarm.bench [env|train|planners|scale|routing|policy] [--threads N]`` (``make bench``).

Each benchmark prints its configuration and its figures. Timings are wall-clock medians of
repeated blocks after a warm-up, so that one slow block (the other core busy) does not dominate.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import torch

from uavswarm.errors import UavswarmError, exit_on_user_error
from uavswarm.task.env import CoverageEnv
from uavswarm.task.maps import load_map

BENCHMARKS: dict[str, Callable[[argparse.Namespace], None]] = {}


def benchmark(name: str):
    def register(fn):
        BENCHMARKS[name] = fn
        return fn

    return register


def median_seconds(fn: Callable[[], None], blocks: int = 5) -> float:
    fn()  # warm-up
    times = []
    for _ in range(blocks):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


@benchmark("env")
def bench_env(args: argparse.Namespace) -> None:
    """Agent-steps per second through ``step_and_maybe_reset`` (9x9, 3 UAVs, random actions)."""
    grid = load_map("9x9").grid
    n, steps = 3, 200
    print(f"[env] map=9x9 uavs={n} steps/block={steps} threads={torch.get_num_threads()} device=cpu")
    for S in (5, 1024):
        env = CoverageEnv(grid, n, (S,), max_cycles=100)
        actions = torch.randint(0, 4, (steps, S, n), generator=torch.Generator().manual_seed(0))
        state = {"td": env.reset()}

        def run(env=env, actions=actions, state=state):
            td = state["td"]
            for k in range(steps):
                td.set(("agents", "action"), actions[k])
                _, td = env.step_and_maybe_reset(td)
            state["td"] = td

        seconds = median_seconds(run)
        rate = steps * S * n / seconds
        print(f"[env] S={S:5d}: {rate:12,.0f} agent-steps/s  ({seconds / steps * 1e3:.3f} ms per cycle)")


def paper_config(mode: str, seeds: list[int], map_name: str = "9x9", n_uavs: int = 3):
    """The proposed system with the authors' fidelity, budgets large enough that no seed stops."""
    from uavswarm.algorithms.paper.config import Fidelity, PaperConfig
    from uavswarm.rl.config import TrainConfig
    from uavswarm.task.maps import load_map

    return TrainConfig(
        layout=load_map(map_name, n_uavs),
        kind="paper",
        model=PaperConfig(),
        mode=mode,
        fidelity=Fidelity(),
        seeds=seeds,
        episodes=1000,
        max_cycles=100_000,
        progress=False,
    )


def matmul_ceiling(S: int, rows: int, inputs: int, hidden: int) -> float:
    """GFLOP/s of a plain batched matmul ``[S, rows, inputs] @ [S, inputs, hidden]``."""
    a, w = torch.randn(S, rows, inputs), torch.randn(S, inputs, hidden)
    k = 50
    seconds = median_seconds(lambda: [torch.bmm(a, w) for _ in range(k)]) / k
    return 2 * S * rows * inputs * hidden / seconds / 1e9


@benchmark("train")
def bench_train(args: argparse.Namespace) -> None:
    """Agent-actions per second, each with its training update (proposed, 9x9, 3 UAVs, S=5).

    GFLOP/s counts the work of a dense implementation of the update
    (:meth:`~uavswarm.algorithms.paper.learner.PaperLearner.multiply_adds`, about 90 million multiply-adds on
    9x9); the learner skips the part of it known to be zero or repeated, so it executes less.
    """
    import tempfile

    from uavswarm.algorithms.paper.algorithm import PaperAlgorithm
    from uavswarm.rl.experiment import Experiment

    S, n, memory = 5, 3, 60
    warm_cycles, timed_cycles, blocks = memory + 2, 40, 5
    ceiling = matmul_ceiling(S, memory, 3 * 81, 1013)
    print(
        f"[train] model=proposed map=9x9 uavs={n} S={S} threads={torch.get_num_threads()} device=cpu "
        f"timed: median of {blocks} blocks of {timed_cycles} cycles"
    )
    print(f"[train] matmul ceiling [S,{memory},243]@[S,243,1013]: {ceiling:.1f} GFLOP/s")
    for mode in ("local", "global"):
        cfg = paper_config(mode, list(range(S)))
        with tempfile.TemporaryDirectory() as tmp:
            experiment = Experiment(cfg, PaperAlgorithm(cfg), Path(tmp))
            per_cycle = n if mode == "global" else 1  # env steps per cycle
            experiment.run(max_steps=warm_cycles * per_cycle)  # fill every memory: updates below are full-size
            # one block is a fraction of a second: its median over blocks, as for the ceiling
            seconds = median_seconds(partial(experiment.run, max_steps=timed_cycles * per_cycle), blocks)
            experiment.collector.shutdown()
        updates = timed_cycles * n * S  # one update per agent-action
        flops = 2 * experiment.algorithm.learner.multiply_adds(memory) * updates
        gflops = flops / seconds / 1e9
        per_action = seconds / updates
        print(
            f"[train] mode={mode:6s}: {updates / seconds:8.1f} agent-actions/s  {per_action * 1e3:6.2f} ms/action  "
            f"{gflops:6.1f} GFLOP/s = {gflops / ceiling:5.1%} of the ceiling  "
            f"x{5 / per_action:,.0f}-x{14 / per_action:,.0f} the authors' 5-14 s/action"
        )


@benchmark("policy")
def bench_policy(args: argparse.Namespace) -> None:
    """Plan time of ``planner=policy``'s greedy flight on generated maps up to 32x32 with 8 UAVs."""
    from uavswarm.algorithms.generalist.paths import forget_distances
    from uavswarm.algorithms.generalist.policy import fly_policy, load_weights
    from uavswarm.planners.policy import SHIPPED_CHECKPOINT
    from uavswarm.task.generator import MapSpec, generate_map

    if not SHIPPED_CHECKPOINT.is_file():
        print(f"[policy] skipped: no shipped checkpoint at {SHIPPED_CHECKPOINT} (make generalist)")
        return
    net, _ = load_weights(SHIPPED_CHECKPOINT)
    print(f"[policy] checkpoint={SHIPPED_CHECKPOINT.name} threads={torch.get_num_threads()} device=cpu")
    for size, uavs in ((9, 3), (16, 4), (32, 8)):
        layout = generate_map(MapSpec(size, size, 0.15, "mixed", "corner", uavs, seed=0))
        flights: list = []

        def plan(layout=layout, flights=flights) -> None:
            forget_distances()  # every plan from nothing, as a new map's
            flights.append(fly_policy(net, layout)[0])

        seconds = median_seconds(plan, blocks=3)
        flight = flights[-1]
        print(
            f"[policy] {size}x{size} free={layout.free_cells} uavs={uavs}: {flight.total_actions} actions, "
            f"{seconds:.2f} s per plan, {flight.total_actions / seconds:,.0f} actions/s, "
            f"{flight.fallback_moves} fallback moves"
        )
    bench_search(net)


def bench_search(net: torch.nn.Module, flights: int = 64) -> None:
    """Flights per second of ``planner=policy``'s search (no time limit), eight side by side as
    planned and, for comparison, one at a time."""
    from uavswarm.algorithms.generalist import policy
    from uavswarm.algorithms.generalist.paths import forget_distances
    from uavswarm.task.generator import MapSpec, generate_map

    for size, uavs in ((9, 3), (16, 4), (32, 8)):
        layout = generate_map(MapSpec(size, size, 0.15, "mixed", "corner", uavs, seed=0))
        figures = []
        for together in (policy.SEARCH_TOGETHER, 1):
            forget_distances()
            generator = torch.Generator().manual_seed(0)
            started = time.perf_counter()
            _, best, flown = policy.search_alone(
                net, layout, flights, policy.SEARCH_TEMPERATURES, generator, lambda: False, together
            )
            figures.append((together, flown / (time.perf_counter() - started), best.total_actions))
        print(
            f"[search] {size}x{size} free={layout.free_cells} uavs={uavs} flights={flights}: "
            + ", ".join(f"{n} at a time {rate:,.0f} flights/s (best {best})" for n, rate, best in figures)
        )


def _register_planners() -> None:
    from uavswarm.planners.bench import bench_planners
    from uavswarm.planners.routing import bench_routing
    from uavswarm.planners.scale import bench_scale

    benchmark("planners")(bench_planners)
    benchmark("scale")(bench_scale)
    benchmark("routing")(bench_routing)


_register_planners()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", choices=[*BENCHMARKS, []], help="benchmarks to run (default: all)")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1)")
    parser.add_argument("--time-limit", type=float, default=None, help="planners, scale, routing: seconds per plan")
    parser.add_argument("--out", type=Path, default=None, help="scale: where scale.csv and scale.png go")
    args = parser.parse_args(argv)
    if args.threads < 1:
        exit_on_user_error(UavswarmError(f"--threads must be at least 1, got {args.threads}"))
    if args.time_limit is not None and not args.time_limit > 0:
        exit_on_user_error(UavswarmError(f"--time-limit must be a positive number of seconds, got {args.time_limit}"))
    torch.set_num_threads(args.threads)
    # the scale and routing benchmarks take minutes: they run only when named
    for name in args.names or [name for name in BENCHMARKS if name not in ("scale", "routing")]:
        BENCHMARKS[name](args)


if __name__ == "__main__":
    main()
