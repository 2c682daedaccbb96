"""The generalist's training maps: generated from the run's seed, never a held-out one.

Map ``k`` of a run is fixed by ``(seed, k)``: its size (each side uniform in
``[min_size, max_size]``, square half the time), obstacle density (uniform in
``[0, max_density]``), shape, launch and swarm size (uniform in ``[1, max_uavs]``, at most a
tenth of the cells) are drawn from the stream ``(seed, stream, k)`` (``stream``: :data:`TRAINING_MAPS` for the DQN
stage, another tag for a stage that must not see the same maps), and its generator
seed lies below :data:`~uavswarm.task.suite.TRAINING_SEED_LIMIT`, the suite's seeds above it.
A map equal to a suite map (test, validation or paper: :func:`~uavswarm.task.suite.held_out`)
is never returned: the next draw of the same stream replaces it.
"""

from __future__ import annotations

import random

from uavswarm.errors import MapError
from uavswarm.seeding import derive_seed
from uavswarm.task.generator import LAUNCHES, SHAPES, MapSpec, generate_map
from uavswarm.task.maps import Map
from uavswarm.task.suite import TRAINING_SEED_LIMIT, held_out

TRAINING_MAPS = 11  # the stream tag of the training maps


class TrainingMaps:
    """``maps(k)``: the ``k``-th training map of a run (see the module docstring)."""

    def __init__(
        self, seed: int, min_size: int, max_size: int, max_uavs: int, max_density: float, stream: int = TRAINING_MAPS
    ):
        self.seed, self.min_size, self.max_size = seed, min_size, max_size
        self.max_uavs, self.max_density, self.stream = max_uavs, max_density, stream

    def __call__(self, k: int) -> Map:
        rng = random.Random(derive_seed(self.seed, self.stream, k))
        while True:
            height = rng.randint(self.min_size, self.max_size)
            width = height if rng.random() < 0.5 else rng.randint(self.min_size, self.max_size)
            uavs = rng.randint(1, max(1, min(self.max_uavs, height * width // 10)))
            spec = MapSpec(
                height=height,
                width=width,
                density=round(rng.uniform(0.0, self.max_density), 3),
                shape=SHAPES[rng.randrange(len(SHAPES))],
                launch=LAUNCHES[rng.randrange(len(LAUNCHES))],
                uavs=uavs,
                seed=rng.randrange(TRAINING_SEED_LIMIT),
            )
            try:
                layout = generate_map(spec)
            except MapError:
                continue  # too dense for its swarm: draw again
            if not held_out(layout):
                return layout
