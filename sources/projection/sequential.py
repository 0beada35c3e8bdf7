"""Sequential sampling: stop adding rollouts once every verdict is clear.

A projection decides, for every movable body, whether it is *expected to move*
(``p_moved`` ≥ ``expect_move_at``, 0.5), and for the world whether anything is
(``p_any_moved`` ≥ 0.5). Where a scene is clear-cut (a cup on a table, a cup in mid-air),
16 rollouts say nothing that 8 do not; where it is close to the line, they do. So the
rollouts run in *rounds* of ``min_samples`` (8), up to ``samples`` (16) in all, and after
each round but the last the verdicts are tested.

**The rule.** After round i (n rollouts so far), a count of k moved out of n is *clear*
when the exact binomial test rejects "the true probability is on the other side of the
threshold t" at level α_i = ``decision_error`` / 2^i:

* k/n < t (says: stays) is clear when P(Bin(n, t) ≤ k) ≤ α_i;
* k/n ≥ t (says: moves) is clear when P(Bin(n, t) ≥ k) ≤ α_i.

Sampling stops when the count of every movable body and the count of "anything moved" are
clear. ``samples`` is the most that are run; ``samples_used`` says how many were.

**The bound.** For one body (or for ``p_any_moved``) whose true probability p is on the
other side of t, the chance that sampling stops early with its estimate on the wrong side
is at most ``decision_error`` (1 %): if p ≥ t, P(Bin(n, p) ≤ k) ≤ P(Bin(n, t) ≤ k) ≤ α_i
(the binomial distribution function falls as p rises, and the same in the other
direction), and the rounds spend α_1 + α_2 + ... < ``decision_error``. Sampling that runs
to ``samples`` has the error of a fixed number of rollouts, as before. The bound is per
verdict; over m bodies, by the union bound, at most m × ``decision_error`` for any of
them, though a body far from the line (p near 0 or 1) contributes almost nothing.

With the defaults, the first round stops exactly when each body moved in all 8 rollouts or
in none (and the same for "anything"): a body with p = 0.5 does that with probability
2 × 0.5^8 = 0.8 %, and the wrong half of those is 0.4 % ≤ α_1 = 0.5 %. Otherwise all 16
are run. ``p_moved`` is what it always was, the fraction of the rollouts run in which the
body moved; the rule decides only how many are run. Stopping when the first 8 agree pulls
the mean of that fraction towards 0 or 1, by p(1 − p)(p^7 − (1 − p)^7)/2 for one body: at
most 0.022 (at p = 1/9 and 8/9), a fifth of the spread of a 16-rollout estimate (tested in
``tests/sources/projection/test_sequential.py``).

>>> clear(0, 8, 0.5, 0.005), clear(8, 8, 0.5, 0.005), clear(1, 8, 0.5, 0.005)
(True, True, False)
>>> rounds(16, 8), rounds(20, 8), rounds(6, 8)
([8, 16], [8, 16, 20], [6])
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence

__all__ = ["binomial_cdf", "clear", "look_level", "rounds", "decided", "sample"]

Rows = Sequence[Sequence[bool]]
"""Per rollout, whether each body moved in it (the same bodies, in the same order)."""


def binomial_cdf(k: int, n: int, p: float) -> float:
    """P(X ≤ k) for X ~ Binomial(n, p), summed exactly term by term (in logarithms, so
    that it holds for any n up to the samples limit).

    >>> round(binomial_cdf(0, 8, 0.5) * 256, 12), round(binomial_cdf(1, 8, 0.5) * 256, 12)
    (1.0, 9.0)
    """
    if k < 0:
        return 0.0
    if k >= n or p <= 0.0:
        return 1.0
    if p >= 1.0:
        return 0.0
    lp, lq = math.log(p), math.log1p(-p)
    lgn = math.lgamma(n + 1)
    total = 0.0
    for i in range(k + 1):
        total += math.exp(lgn - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * lp
                          + (n - i) * lq)
    return min(1.0, total)


def clear(k: int, n: int, threshold: float, level: float) -> bool:
    """Whether ``k`` moved of ``n`` puts the probability clearly on one side of
    ``threshold`` at ``level`` (see the module docstring)."""
    if k < threshold * n:
        return binomial_cdf(k, n, threshold) <= level
    return binomial_cdf(n - k, n, 1.0 - threshold) <= level  # P(Bin(n, t) ≥ k)


def look_level(round_: int, error: float) -> float:
    """The level spent at the test after round ``round_`` (1, 2, ...): ``error`` / 2^i, so
    that all the tests together spend less than ``error``."""
    return error / 2.0 ** round_


def rounds(samples: int, size: int) -> list[int]:
    """The numbers of rollouts after each round: ``size``, 2 × ``size``, ... up to
    ``samples`` (the last round may be smaller)."""
    size = max(1, min(size, samples))
    ends = list(range(size, samples, size))
    return [*ends, samples]


def decided(counts: Iterable[int], n: int, threshold: float, round_: int,
            error: float) -> bool:
    """Whether every count (of ``n`` rollouts) is clear after round ``round_``."""
    level = look_level(round_, error)
    return all(clear(k, n, threshold, level) for k in counts)


def sample(run: Callable[[int, int], Rows], samples: int, size: int, threshold: float,
           error: float) -> int:
    """Run rollouts in rounds until every verdict is clear or ``samples`` have run; return
    how many ran. ``run(first, end)`` runs rollouts ``first`` ... ``end`` − 1 and returns,
    for each, whether each body moved. After each round but the last, the count of every
    body and the count of rollouts in which any body moved are tested (:func:`decided`);
    ``error`` = 0 runs them all.

    >>> sample(lambda first, end: [[True, False]] * (end - first), 16, 8, 0.5, 0.01)
    8
    >>> sample(lambda first, end: [[k % 2 == 0] for k in range(first, end)], 16, 8, 0.5, 0.01)
    16
    """
    moved: list[list[int]] = []
    n = 0
    for number, end in enumerate(rounds(samples, size), start=1):
        rows = run(n, end)
        if len(rows) != end - n:
            raise ValueError(f"asked for {end - n} rollouts, got {len(rows)}")
        moved.extend([int(flag) for flag in row] for row in rows)
        n = end
        if n < samples and error > 0:
            counts = [sum(column) for column in zip(*moved)]
            counts.append(sum(any(row) for row in moved))
            if decided(counts, n, threshold, number, error):
                break
    return n
