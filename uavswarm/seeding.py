"""Named random streams: every random draw of a run comes from a stream derived from its seed.

A stream is named by the run seed and a few integer tags (what draws from it), so a seed's
numbers never depend on which other seeds share the batch.
"""

from __future__ import annotations

import numpy as np

# The tags of the streams, one per consumer (the second value of ``derive_seed``).
NETWORK_INIT = 1
EXPLORATION = 2
MEMORY_SAMPLING = 3
BEST_EPISODE_SAMPLING = 4


def derive_seed(seed: int, *tags: int) -> int:
    """A seed for the random stream ``(seed, *tags)``; independent of which other seeds run."""
    return int(np.random.SeedSequence([seed, *tags]).generate_state(1)[0])
