"""Learning the activity model from stop sequences: supervised counts, or Baum-Welch.

Both keep the model's *structure* (its activities and the locations of their steps, as a
person would write them down) and learn its *numbers* from data.

:func:`learn_supervised` — from labelled stops (:class:`~.model.LabelledStop`: activity,
step, detected location, dwell), by counting, with additive (Laplace) smoothing ``alpha``
(default 0.1; Laplace's 1 would pull a certain transition seen 60 times down to
(60 + 1) / (60 + 11) = 0.86 over eleven targets) on every count:

- ``start``: the first activity of each sequence; P = (n + α) / (N + α·K).
- ``next``: at each activity boundary (the activity changes, or its step does not move on),
  the activity that follows, and ``end`` after a sequence's last; likewise smoothed over
  the activities and ``end``.
- ``skip``: among the moves where a step could be left out (see :mod:`.model`), the share
  that left one out; P = (skips + α) / (moves + 2α).
- ``accuracy``: the share of stops whose detected location is their step's location,
  (hits + α) / (stops + 2α).
- each step's dwell: the mean and standard deviation (n − 1) of its stops' dwell times;
  a step seen fewer than twice keeps the structure's values.

:func:`baum_welch` — from unlabelled sequences of detected location indices: tied
expectation-maximisation on the flattened HMM (:mod:`.hmm`). The E-step is the scaled
forward-backward pass; the M-step re-estimates the *hierarchical* parameters, not the
flattened matrices: each entry of π and A is a sum of path terms ``skip^i (1 − skip)^j ·
P(b | a) · P(start c)``, and its expected count is shared among its terms in proportion to
their values, giving expected counts of every activity transition, start, skip and
non-skip; the accuracy is the expected share of stops whose state's location is the one
detected. It stops when the log-likelihood gains less than ``tol`` (1e-6), or after
``n_iter`` (200) iterations, and returns an :class:`~.model.ActivityModel` with the
structure's steps and dwell times (locations alone say nothing about dwell). The
log-likelihood never decreases from one iterate to the next (EM). Transitions that are
zero at the start stay zero. Unlabelled stops cannot tell apart activities that look alike
(the three meals are each one stop at the table): Baum-Welch recovers the routine as the
observations see it, not its labels.

**How well they recover a known model** (tested in
``tests/sources/human_activity/test_learn.py``, 200 routines sampled from
``worlds/morning_routine.activities.yaml``, learning started from the same structure with
uniform start and transitions, accuracy 0.7, skip 0.2 and dwell 10 ± 5 s):

- supervised (seeds 0-4): every start and transition probability within four standard
  errors of its estimate (4·sqrt(p(1 − p)/n), n the activity's departures, plus the
  smoothing's 1.1/n) and never more than 0.2 off (measured: at most 0.16, on a
  transition seen 77 times); accuracy and skip within 0.02 (measured ≤ 0.005); every
  step's mean dwell within four standard errors (4·sd/sqrt(n));
- Baum-Welch (seed 0): accuracy and skip within 0.03 (measured ≤ 0.011 over seeds 0-2),
  start within 0.1 (≤ 0.034), and the log-likelihood of 200 held-out routines within 2 %
  of the true model's (measured 0.6-0.9 %; the starting point's is 65-80 % worse).

Examples
--------
>>> import numpy as np
>>> from kb_expect.io.bundled import bundled_file
>>> from .model import load_model
>>> true = load_model(bundled_file("morning_routine.activities.yaml"))
>>> rng = np.random.default_rng(0)
>>> data = [true.sample(rng) for _ in range(50)]
>>> learned = learn_supervised(true, data)
>>> abs(learned.accuracy - true.accuracy) < 0.05
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from kb_expect.errors import InputError

from .hmm import Array, FlatHMM, emissions
from .model import END, Activity, ActivityModel, LabelledStop, Step

__all__ = ["learn_supervised", "baum_welch"]


def _instances(seq: Sequence[LabelledStop]) -> list[tuple[str, list[LabelledStop]]]:
    """A sequence cut into activity instances."""
    out: list[tuple[str, list[LabelledStop]]] = []
    for s in seq:
        if out and out[-1][0] == s.activity and s.step > out[-1][1][-1].step:
            out[-1][1].append(s)
        else:
            out.append((s.activity, [s]))
    return out


def learn_supervised(structure: ActivityModel, sequences: Sequence[Sequence[LabelledStop]],
                     *, alpha: float = 0.1, min_spread: float = 1e-3) -> ActivityModel:
    """The model's numbers counted from labelled stops (see the module docstring).

    ``alpha`` is the additive smoothing of the counts; ``min_spread`` (seconds) is the
    smallest standard deviation a learned dwell time gets, so that a step seen with the same
    dwell every time does not become a zero-width expectation that any other dwell breaks.
    """
    if alpha < 0 or not math.isfinite(alpha):
        raise InputError(f"must be a finite number >= 0, got {alpha!r}", field="alpha")
    names = structure.activity_names
    index = {a: i for i, a in enumerate(names)}
    k = len(names)
    start = np.full(k, alpha)
    trans = np.full((k, k + 1), alpha)  # the last column: end
    skips = moves = hits = stops = 0
    dwell: dict[tuple[str, int], list[float]] = {}
    for n, seq in enumerate(sequences):
        for j, s in enumerate(seq):
            if s.activity not in index:
                raise InputError(f"unknown activity {s.activity!r}",
                                 field=f"sequences[{n}][{j}].activity")
            steps = structure.activity(s.activity).steps
            if not 0 <= s.step < len(steps):
                raise InputError(f"activity {s.activity!r} has no step {s.step}",
                                 field=f"sequences[{n}][{j}].step")
            stops += 1
            hits += s.location == steps[s.step].location
            dwell.setdefault((s.activity, s.step), []).append(float(s.dwell))
        parts = _instances(seq)
        if not parts:
            continue
        start[index[parts[0][0]]] += 1
        for (a, _), (b, _) in zip(parts, parts[1:]):
            trans[index[a], index[b]] += 1
        trans[index[parts[-1][0]], k] += 1
        for a, visits in parts:
            n_steps = len(structure.activity(a).steps)
            path = [-1, *(v.step for v in visits), n_steps]
            for p, q in zip(path, path[1:]):
                can_skip = p + 2 <= n_steps if p >= 0 else n_steps >= 2
                if can_skip and q - p <= 2:
                    moves += 1
                    skips += q - p == 2
    acts = []
    for i, act in enumerate(structure.activities):
        row = trans[i] / trans[i].sum()
        nxt = {b: float(row[j]) for j, b in enumerate(names) if row[j] > 0}
        if row[k] > 0:
            nxt[END] = float(row[k])
        new_steps = []
        for j, step in enumerate(act.steps):
            ds = dwell.get((act.name, j), [])
            if len(ds) >= 2:
                step = Step(step.location, float(np.mean(ds)),
                            max(min_spread, float(np.std(ds, ddof=1))))
            new_steps.append(step)
        acts.append(Activity(act.name, tuple(new_steps), nxt))
    p_start = start / start.sum()
    return ActivityModel(
        structure.name, structure.locations, tuple(acts),
        {a: float(p_start[i]) for i, a in enumerate(names) if p_start[i] > 0},
        (hits + alpha) / (stops + 2 * alpha) if stops + alpha > 0 else structure.accuracy,
        (skips + alpha) / (moves + 2 * alpha) if moves + alpha > 0 else structure.skip)


def _forward_backward(pi: Array, A: Array, B: Array, obs: Sequence[int]
                      ) -> tuple[Array, Array, float]:
    """γ (T×S), Σ_t ξ_t (S×S) and log P(obs), by the scaled forward-backward pass."""
    n_t, n_s = len(obs), pi.shape[0]
    alpha = np.empty((n_t, n_s))
    c = np.empty(n_t)
    a = pi * B[:, obs[0]]
    for t in range(n_t):
        if t:
            a = (alpha[t - 1] @ A) * B[:, obs[t]]
        c[t] = a.sum()
        if not c[t] > 0:
            raise InputError(f"the model gives observation {t} ({obs[t]}) no probability",
                             field="sequences")
        alpha[t] = a / c[t]
    beta = np.empty((n_t, n_s))
    beta[-1] = 1.0
    xi = np.zeros((n_s, n_s))
    for t in range(n_t - 2, -1, -1):
        b = B[:, obs[t + 1]] * beta[t + 1]
        xi += np.outer(alpha[t], b) * A / c[t + 1]
        beta[t] = (A @ b) / c[t + 1]
    gamma = alpha * beta
    gamma /= gamma.sum(axis=1, keepdims=True)
    return gamma, xi, float(np.log(c).sum())


class _Terms:
    """The flattened HMM's entries as sums of products of the hierarchical parameters.

    Each entry of π and A (see :mod:`.hmm`) is a sum of *path terms*, each
    ``skip^ns · (1 − skip)^n1s · T[a, b] · start[c]`` (the T or start factor absent where
    the path has none); the tied M-step shares each entry's expected count among its terms
    in proportion to their values.
    """

    def __init__(self, model: ActivityModel) -> None:
        act = {a.name: i for i, a in enumerate(model.activities)}
        k = len(model.activities)
        first, n = [], 0
        for a in model.activities:
            first.append(n)
            n += len(a.steps)
        rows: list[tuple[int, int, int, int, int, int, int]] = []  # i, j, ns, n1s, a, b, c

        def entries(b: int) -> list[tuple[int, int, int]]:
            """(state, ns, n1s) of entering activity b."""
            if len(model.activities[b].steps) >= 2:
                return [(first[b], 0, 1), (first[b] + 1, 1, 0)]
            return [(first[b], 0, 0)]

        pi_rows = [(j, ns, n1s, c) for c in range(k) for j, ns, n1s in entries(c)]
        for ai, a in enumerate(model.activities):
            n_steps = len(a.steps)
            for step in range(n_steps):
                i = first[ai] + step
                if step + 1 < n_steps:
                    rows.append((i, i + 1, 0, 1, -1, -1, -1))
                if step + 2 < n_steps:
                    rows.append((i, i + 2, 1, 0, -1, -1, -1))
                exit_ns = 0 if step + 1 == n_steps else 1 if step + 2 == n_steps else -1
                if exit_ns < 0:
                    continue
                for b in range(k):
                    for j, ns, n1s in entries(b):
                        rows.append((i, j, exit_ns + ns, n1s, ai, b, -1))
                for c in range(k):  # the end, then a new routine
                    for j, ns, n1s in entries(c):
                        rows.append((i, j, exit_ns + ns, n1s, ai, k, c))
        r = np.array(rows, dtype=np.intp)
        self.i, self.j, self.ns, self.n1s, self.a, self.b, self.c = r.T
        p = np.array(pi_rows, dtype=np.intp)
        self.pj, self.pns, self.pn1s, self.pc = p.T
        self.n_states, self.k = n, k
        self.act = act

    def values(self, T: Array, start: Array, skip: float) -> tuple[Array, Array]:
        """Each A term's and each π term's value."""
        sk = skip ** self.ns * (1.0 - skip) ** self.n1s
        tf = np.where(self.a >= 0, T[np.maximum(self.a, 0), np.maximum(self.b, 0)], 1.0)
        cf = np.where(self.c >= 0, start[np.maximum(self.c, 0)], 1.0)
        pv = skip ** self.pns * (1.0 - skip) ** self.pn1s * start[self.pc]
        return sk * tf * cf, pv

    def matrices(self, T: Array, start: Array, skip: float) -> tuple[Array, Array]:
        """π and A."""
        v, pv = self.values(T, start, skip)
        A = np.zeros((self.n_states, self.n_states))
        np.add.at(A, (self.i, self.j), v)
        pi = np.zeros(self.n_states)
        np.add.at(pi, self.pj, pv)
        return pi, A


def _parameters(model: ActivityModel) -> tuple[Array, Array]:
    names = model.activity_names
    T = np.array([[a.next.get(b, 0.0) for b in names] + [a.next.get(END, 0.0)]
                  for a in model.activities])
    return T, np.array([model.start.get(a, 0.0) for a in names])


def baum_welch(model: ActivityModel, sequences: Sequence[Sequence[int]], *,
               n_iter: int = 200, tol: float = 1e-6) -> tuple[ActivityModel, list[float]]:
    """Re-estimate ``model``'s start and transition probabilities, skip probability and
    detection accuracy from unlabelled sequences of location indices (see the module
    docstring); the learned model, and the log-likelihood of each iterate (the last is the
    returned model's)."""
    seqs = [[int(o) for o in s] for s in sequences if len(s)]
    if not seqs:
        raise InputError("needs at least one non-empty sequence", field="sequences")
    n_sym = len(model.locations)
    for i, seq in enumerate(seqs):
        if min(seq) < 0 or max(seq) >= n_sym:
            raise InputError(f"location indices must lie in [0, {n_sym}), got "
                             f"{min(seq)}..{max(seq)}", field=f"sequences[{i}]")
    terms = _Terms(model)
    T, start = _parameters(model)
    skip, acc = model.skip, model.accuracy
    own = FlatHMM.from_model(model).state_location
    history: list[float] = []
    for _ in range(n_iter + 1):
        pi, A = terms.matrices(T, start, skip)
        B = emissions(own, n_sym, acc)
        g0 = np.zeros(terms.n_states)
        xi = np.zeros_like(A)
        hits = total_obs = 0.0
        total = 0.0
        for seq in seqs:
            gamma, x, ll = _forward_backward(pi, A, B, seq)
            total += ll
            g0 += gamma[0]
            xi += x
            hits += float(gamma[np.asarray(seq)[:, None] == own[None, :]].sum())
            total_obs += len(seq)
        history.append(total)
        if len(history) > n_iter or (len(history) > 1 and total - history[-2] < tol):
            break
        v, pv = terms.values(T, start, skip)
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(A[terms.i, terms.j] > 0, xi[terms.i, terms.j] * v /
                         A[terms.i, terms.j], 0.0)
            pw = np.where(pi[terms.pj] > 0, g0[terms.pj] * pv / pi[terms.pj], 0.0)
        t_counts = np.zeros_like(T)
        has_t = terms.a >= 0
        np.add.at(t_counts, (terms.a[has_t], terms.b[has_t]), w[has_t])
        s_counts = np.zeros_like(start)
        has_c = terms.c >= 0
        np.add.at(s_counts, terms.c[has_c], w[has_c])
        np.add.at(s_counts, terms.pc, pw)
        yes = float((w * terms.ns).sum() + (pw * terms.pns).sum())
        no = float((w * terms.n1s).sum() + (pw * terms.pn1s).sum())
        rows = t_counts.sum(axis=1, keepdims=True)
        T = np.where(rows > 0, t_counts / np.where(rows > 0, rows, 1.0), T)
        start = s_counts / s_counts.sum()
        skip = yes / (yes + no) if yes + no > 0 else skip
        acc = hits / total_obs
    names = model.activity_names
    acts = tuple(Activity(a.name, a.steps, {
        **{b: float(T[i, j]) for j, b in enumerate(names) if T[i, j] > 0},
        **({END: float(T[i, -1])} if T[i, -1] > 0 else {})})
        for i, a in enumerate(model.activities))
    return (ActivityModel(model.name, model.locations, acts,
                          {a: float(start[i]) for i, a in enumerate(names) if start[i] > 0},
                          float(acc), float(skip)), history)
