"""Named random streams: one independent generator per purpose, all fixed by one episode seed.

`purpose_rng(seed, "domain_randomization")` is a child of `seed` keyed by the purpose's name, not by
its position, so a stream drawn more or less often (randomization switched on, noise added, another
purpose introduced) never shifts the numbers any other purpose draws. The layout keeps the env's
`np_random` (gymnasium's generator for `seed`, the root of the tree), so it is independent of them too.
"""

from __future__ import annotations

import zlib

import numpy as np

# Purposes in use: a new one only needs a new name.
DOMAIN_RANDOMIZATION = "domain_randomization"
EXPLORE_GRASP = "explore_grasp"  # grasp candidates and pre-grasp distances of exploration skills
EXPLORE_PLACE = "explore_place"  # placement points, heights, yaws and pre-place distances
EXPLORE_MOTION = "explore_motion"  # motion-planner seeds and press orientations
POLICY_SAMPLING = "policy_sampling"  # a policy's own noise (diffusion's) during a batch of rollouts


def purpose_seed(seed: int, purpose: str) -> np.random.SeedSequence:
    """The seed sequence of `purpose`'s stream under `seed` (a non-negative integer)."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"a seed must be a non-negative integer, got {seed!r}")
    return np.random.SeedSequence(int(seed), spawn_key=(zlib.crc32(purpose.encode()),))


def purpose_rng(seed: int, purpose: str) -> np.random.Generator:
    """A generator for `purpose` alone, the same for the same `(seed, purpose)` in every process."""
    return np.random.Generator(np.random.PCG64(purpose_seed(seed, purpose)))


def purpose_torch_seed(seed: int, purpose: str) -> int:
    """An integer for `torch.manual_seed`, the same for the same `(seed, purpose)` in every process."""
    return int(purpose_seed(seed, purpose).generate_state(1, np.uint64)[0] >> np.uint64(1))
