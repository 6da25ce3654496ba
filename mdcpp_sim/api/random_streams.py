"""Named random streams derived from a run's seed (docs/model.md, "Random streams and determinism").

Every random draw in a run comes from ``streams.get(name)``: a numpy Generator seeded from the
run seed and a fixed name. Streams are independent of one another and of the order in which they
are first asked for, so that adding a draw to one stream never shifts another. This is what
makes trial ``k`` use the same targets and the same jitter whichever algorithm runs.
"""

from __future__ import annotations

import hashlib

import numpy as np


def name_key(name: str) -> int:
    """A stable 64-bit integer for a stream name (independent of Python's hash seed)."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little")


class RandomStreams:
    """Hands out one independent, reproducible numpy Generator per name."""

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)
        self._streams: dict[str, np.random.Generator] = {}

    def get(self, name: str) -> np.random.Generator:
        """The stream called ``name``; the same object on every call within a run."""
        gen = self._streams.get(name)
        if gen is None:
            gen = np.random.default_rng(np.random.SeedSequence([self.seed, name_key(name)]))
            self._streams[name] = gen
        return gen
