"""Speed figures: ``python -m uavswarm.bench [env] [--threads N]`` (``make bench``).

Each benchmark prints its configuration and its figures. Timings are wall-clock medians of
repeated blocks after a warm-up, so that one slow block (the other core busy) does not dominate.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch

from uavswarm.env import CoverageEnv
from uavswarm.maps import load_map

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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", choices=[*BENCHMARKS, []], help="benchmarks to run (default: all)")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    for name in args.names or BENCHMARKS:
        BENCHMARKS[name](args)


if __name__ == "__main__":
    main()
