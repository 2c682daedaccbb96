"""The benchmark suite of a generalist planner: fixed maps it is judged on, never trained on.

Three splits (``docs/generalist/suite.md``):

* ``paper``: the paper's 15 cases, maps 5x5 to 9x9 with 1-3 UAVs;
* ``test``: 48 generated maps, 24 small (6x6 to 10x10, square or not, 1-3 UAVs) and 24 large
  (12x12 to 32x32, 2-8 UAVs): reported, never used for any choice;
* ``validation``: 12 generated maps drawn the same way (6 small, 6 large), used to pick
  checkpoints and settings.

Generated case ``i`` of a split has the seed ``TEST_SEEDS + i`` or ``VALIDATION_SEEDS + i``; its
size comes from its size class's list in turn, its shape and launch kind from the lists in turn
(every shape with every launch kind), and its density (0.05-0.30) and UAVs from
``random.Random(seed)``; the same seed is the map's. Training draws map seeds from
``[0, TRAINING_SEED_LIMIT)`` only, and :func:`held_out` refuses any suite map besides.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from functools import cache

from uavswarm.errors import MapError
from uavswarm.task.generator import LAUNCHES, SHAPES, MapSpec, generate_map
from uavswarm.task.maps import PAPER_MAPS, Map, load_map

TRAINING_SEED_LIMIT = 10_000_000
TEST_SEEDS = 10_000_000
VALIDATION_SEEDS = 20_000_000
SPLITS = ("paper", "validation", "test")

SMALL_SIZES = ((6, 6), (7, 9), (8, 8), (8, 10), (9, 9), (6, 8), (10, 10), (9, 7), (7, 7), (10, 8), (6, 10), (9, 10))
LARGE_SIZES = (
    (12, 12),
    (16, 16),
    (12, 20),
    (24, 24),
    (32, 32),
    (20, 12),
    (16, 24),
    (20, 20),
    (12, 16),
    (24, 32),
    (28, 28),
    (16, 32),
)
UAVS = {"small": (1, 3), "large": (2, 8)}  # inclusive ranges per size class


@dataclass(frozen=True)
class Case:
    """One suite case: a generated map (``spec``) or one of the paper's (``paper_map``), for ``uavs`` UAVs."""

    name: str
    split: str
    spec: MapSpec | None
    paper_map: str | None
    uavs: int

    def layout(self) -> Map:
        """The case's map (generated cases are named after the case)."""
        if self.spec is not None:
            return generate_map(self.spec, self.name)
        return load_map(self.paper_map, self.uavs)


def generated_cases(split: str, base: int, counts: dict[str, int]) -> list[Case]:
    """``counts[size class]`` cases of ``split``, seeds ``base + i`` in order over the classes
    (the suite's own splits, and maps drawn the same way from other seeds)."""
    found = []
    i = 0
    for size_class, count in counts.items():
        sizes = SMALL_SIZES if size_class == "small" else LARGE_SIZES
        for k in range(count):
            seed = base + i
            rng = random.Random(seed)
            low, high = UAVS[size_class]
            height, width = sizes[k % len(sizes)]
            spec = MapSpec(
                height=height,
                width=width,
                density=rng.randrange(5, 31) / 100,
                shape=SHAPES[k % len(SHAPES)],
                launch=LAUNCHES[k % len(LAUNCHES)],
                uavs=rng.randrange(low, high + 1),
                seed=seed,
            )
            found.append(Case(f"{split}-{size_class}-{k:02d}", split, spec, None, spec.uavs))
            i += 1
    return found


CASES: tuple[Case, ...] = (
    *(Case(f"paper-{name}-{n}uav", "paper", None, name, n) for name in PAPER_MAPS for n in (1, 2, 3)),
    *generated_cases("validation", VALIDATION_SEEDS, {"small": 6, "large": 6}),
    *generated_cases("test", TEST_SEEDS, {"small": 24, "large": 24}),
)


def cases(split: str | None = None) -> list[Case]:
    """The cases of ``split`` (all of them when None), in suite order."""
    if split is not None and split not in SPLITS:
        raise MapError(f"unknown split {split!r}: use one of {', '.join(SPLITS)}")
    return [c for c in CASES if split is None or c.split == split]


def case(name: str) -> Case:
    """The case called ``name``."""
    for found in CASES:
        if found.name == name:
            return found
    raise MapError(f"unknown suite case {name!r}: e.g. {CASES[0].name}, {cases('test')[0].name}")


def _key(layout: Map) -> tuple:
    return tuple(layout.grid), tuple(layout.starts)


@cache
def _held_out_keys() -> frozenset:
    # built once, on the first call: generating the 60 maps takes a fraction of a second
    return frozenset(_key(c.layout()) for c in CASES)


def held_out(layout: Map) -> bool:
    """Whether ``layout`` (its grid and starts, whatever its name) is one of the suite's maps."""
    return _key(layout) in _held_out_keys()
