"""The flattened HMM and its forward filter: what the person is doing, after each stop.

A hierarchical HMM whose activities are left-to-right chains of steps flattens exactly into
a one-level HMM with one state per (activity, step):

- from step k of activity a the person goes to step k+1 with probability 1 − skip, to step
  k+2 with probability skip (where k+2 is a step, or the activity's end);
- from the last step (or by skipping past it) they leave a, and enter activity b with
  a's transition probability P(b | a) (an ``end`` goes to the start distribution), at b's
  first step with probability 1 − skip or its second with probability skip (one-step
  activities are always entered at their step);
- a state emits its step's location with probability ``accuracy`` and each other location
  with (1 − accuracy) / (L − 1).

Several paths to the same state (a skip that leaves a, and a plain move on) add up.

:class:`ForwardFilter` is the scaled forward algorithm: after each observed stop location
o, ``alpha ← normalise((alpha A) ∘ B[:, o])`` (the first stop uses π instead of alpha A),
so alpha is P(state | stops so far) and never underflows; the log-likelihood is the sum of
the logs of the normalisers. From alpha it gives P(activity), P(next stop's location) and
the posterior mean of any per-state number (the dwell time).

Examples
--------
Two states that each emit their own symbol with P = 0.9 and stay with P = 0.8:

>>> import numpy as np
>>> hmm = FlatHMM(np.array([0.5, 0.5]), np.array([[0.8, 0.2], [0.2, 0.8]]),
...               np.array([[0.9, 0.1], [0.1, 0.9]]))
>>> f = ForwardFilter(hmm)
>>> f.update(0).round(4).tolist()   # 0.5·0.9 / (0.5·0.9 + 0.5·0.1)
[0.9, 0.1]
>>> f.update(0).round(4).tolist()   # pred = [0.74, 0.26]; ·[0.9, 0.1], normalised
[0.9624, 0.0376]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .model import END, ActivityModel

__all__ = ["FlatHMM", "ForwardFilter", "emissions", "forward"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class FlatHMM:
    """A one-level HMM: ``pi`` (S), ``A`` (S×S, rows sum to 1), ``B`` (S×L, rows sum to 1).

    The optional per-state fields say what a state stands for in a flattened activity
    model: its activity (an index into ``activities``), its step, the step's location (an
    index into ``locations``), and its dwell time's mean and standard deviation.
    """

    pi: Array
    A: Array
    B: Array
    activities: tuple[str, ...] = ()
    locations: tuple[str, ...] = ()
    state_activity: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, np.intp))
    state_step: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, np.intp))
    state_location: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, np.intp))
    dwell_mean: Array = field(default_factory=lambda: np.zeros(0))
    dwell_sd: Array = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        s = self.pi.shape[0]
        if self.A.shape != (s, s) or self.B.shape[0] != s:
            raise ValueError(f"shapes do not fit: pi {self.pi.shape}, A {self.A.shape}, "
                             f"B {self.B.shape}")
        if not self.locations:
            object.__setattr__(self, "locations",
                               tuple(str(i) for i in range(self.B.shape[1])))
        if not self.activities:  # a plain HMM: every state its own "activity"
            object.__setattr__(self, "activities", tuple(str(i) for i in range(s)))
            object.__setattr__(self, "state_activity", np.arange(s))

    @property
    def n_states(self) -> int:
        """The number of states."""
        return int(self.pi.shape[0])

    @classmethod
    def from_model(cls, model: ActivityModel) -> FlatHMM:
        """Flatten an activity model (see the module docstring)."""
        loc_index = {x: i for i, x in enumerate(model.locations)}
        act_index = {a.name: i for i, a in enumerate(model.activities)}
        first: list[int] = []
        sa: list[int] = []
        ss: list[int] = []
        sl: list[int] = []
        mean: list[float] = []
        sd: list[float] = []
        for i, a in enumerate(model.activities):
            first.append(len(sa))
            for k, step in enumerate(a.steps):
                sa.append(i)
                ss.append(k)
                sl.append(loc_index[step.location])
                mean.append(step.dwell_mean)
                sd.append(step.dwell_sd)
        n, n_loc, skip = len(sa), len(model.locations), model.skip

        def entry(b: int, weight: float, into: Array) -> None:
            """Add ``weight`` of entering activity b into the row ``into``."""
            k0 = first[b]
            if len(model.activities[b].steps) >= 2:
                into[k0] += weight * (1.0 - skip)
                into[k0 + 1] += weight * skip
            else:
                into[k0] += weight

        start = np.array([model.start.get(a.name, 0.0) for a in model.activities])
        pi = np.zeros(n)
        for b, w in enumerate(start):
            if w:
                entry(b, float(w), pi)
        A = np.zeros((n, n))
        for i, a in enumerate(model.activities):
            k_n = len(a.steps)
            exit_row = np.zeros(n)
            for name, p in a.next.items():
                if name == END:
                    for b, w in enumerate(start):
                        if w:
                            entry(b, p * float(w), exit_row)
                else:
                    entry(act_index[name], p, exit_row)
            for k in range(k_n):
                row = A[first[i] + k]
                if k + 1 == k_n:          # the last step: leave
                    row += exit_row
                elif k + 2 == k_n:        # the one before it: its next, or skip it and leave
                    row[first[i] + k + 1] += 1.0 - skip
                    row += skip * exit_row
                else:
                    row[first[i] + k + 1] += 1.0 - skip
                    row[first[i] + k + 2] += skip
        B = emissions(np.array(sl, np.intp), n_loc, model.accuracy)
        return cls(pi, A, B, model.activity_names, model.locations,
                   np.array(sa, np.intp), np.array(ss, np.intp), np.array(sl, np.intp),
                   np.array(mean, float), np.array(sd, float))


def emissions(state_location: NDArray[np.intp], n_locations: int, accuracy: float) -> Array:
    """The emission matrix of noisy location detection: each state is seen at its own
    location with probability ``accuracy``, elsewhere uniformly.

    >>> emissions(np.array([0, 1]), 3, 0.8).round(2).tolist()
    [[0.8, 0.1, 0.1], [0.1, 0.8, 0.1]]
    """
    n = len(state_location)
    B = np.full((n, n_locations), (1.0 - accuracy) / (n_locations - 1))
    B[np.arange(n), state_location] = accuracy
    return B


class ForwardFilter:
    """The scaled forward filter over an HMM's observations, one at a time (see the module
    docstring).

    Attributes
    ----------
    alpha:
        P(state | the observations so far), or ``None`` before the first.
    log_likelihood:
        log P(the observations so far).
    """

    __slots__ = ("hmm", "alpha", "log_likelihood", "_AT", "_BT", "_AB", "_act", "restarts")

    def __init__(self, hmm: FlatHMM) -> None:
        self.hmm = hmm
        self.alpha: Array | None = None
        self.log_likelihood = 0.0
        self.restarts = 0
        """How often an observation the model gave no probability restarted the filter."""
        self._BT = np.ascontiguousarray(hmm.B.T)  # one row per symbol
        self._AT = np.ascontiguousarray(hmm.A.T)
        self._AB = hmm.A @ hmm.B                  # P(next symbol | state)
        n_act = len(hmm.activities)
        act = np.zeros((hmm.n_states, n_act))
        act[np.arange(hmm.n_states), hmm.state_activity] = 1.0
        self._act = act

    def predicted_states(self) -> Array:
        """P(the next observation's state | the observations so far)."""
        return self.hmm.pi if self.alpha is None else self._AT @ self.alpha

    def update(self, symbol: int) -> Array:
        """Take the next observation (a symbol index) and return the new alpha."""
        emit = self._BT[symbol]
        post = self.predicted_states() * emit
        c = float(post.sum())
        if not c > 0.0 or not math.isfinite(c):  # the model gives this no probability
            self.restarts += 1
            post = self.hmm.pi * emit
            c = float(post.sum())
            if not c > 0.0:
                post = np.full(self.hmm.n_states, 1.0)
                c = float(self.hmm.n_states)
            self.log_likelihood = -math.inf
        elif self.log_likelihood != -math.inf:
            self.log_likelihood += math.log(c)
        self.alpha = post / c
        return self.alpha

    def activity_probabilities(self) -> Array:
        """P(activity | the observations so far), one per ``hmm.activities``."""
        if self.alpha is None:
            return self.hmm.pi @ self._act
        return self.alpha @ self._act

    def next_symbol_probabilities(self) -> Array:
        """P(the next observation's symbol | the observations so far)."""
        if self.alpha is None:
            return self.hmm.pi @ self.hmm.B
        return self.alpha @ self._AB

    def expected(self, per_state: Array) -> float:
        """The posterior mean of a per-state number (e.g. the dwell time)."""
        if self.alpha is None:
            raise ValueError("no observation yet")
        return float(self.alpha @ per_state)


def forward(hmm: FlatHMM, symbols: Sequence[int]) -> tuple[Array, float]:
    """The filtered posteriors of every prefix (row t: P(state_t | o_1..o_t)) and the
    log-likelihood of the whole sequence."""
    f = ForwardFilter(hmm)
    rows = [f.update(int(o)).copy() for o in symbols]
    return (np.array(rows) if rows else np.zeros((0, hmm.n_states))), f.log_likelihood
