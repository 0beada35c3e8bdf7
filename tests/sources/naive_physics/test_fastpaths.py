"""The shortcuts the naive-physics source takes for speed, each checked against the plain
computation it replaces: the numpy broadphase against every pair of boxes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from kb_expect.sources.naive_physics.contacts import overlapping


def brute_pairs(lo: np.ndarray, hi: np.ndarray) -> list[tuple[int, int]]:
    return [(i, j) for i, j in itertools.combinations(range(len(lo)), 2)
            if all(lo[i, k] <= hi[j, k] and lo[j, k] <= hi[i, k] for k in range(3))]


@pytest.mark.parametrize("seed", range(40))
def test_the_broadphase_finds_every_touching_or_overlapping_pair(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 60))
    # integer corners, so that boxes touching exactly (closed intervals) are common
    lo = rng.integers(0, 12, size=(n, 3)).astype(float)
    hi = lo + rng.integers(0, 4, size=(n, 3))
    if seed % 4 == 0 and n:  # one huge box, like the floor's proxy
        lo[0], hi[0] = (-1000.0, -1000.0, -1000.0), (1000.0, 1000.0, 0.0)
    a, b = overlapping(lo, hi)
    assert list(zip(a.tolist(), b.tolist())) == brute_pairs(lo, hi)
