"""Learning recovers a known model from 200 sampled routines, within the tolerances that
sources/human_activity/learn.py documents.

The true model is worlds/morning_routine.activities.yaml; learning starts from its
structure (activities and their steps' locations) with every number wrong: uniform start
and transitions (over the activities and the end), accuracy 0.7, skip 0.2, dwell 10 ± 5 s.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from kb_expect.errors import InputError
from kb_expect.io.bundled import bundled_file
from kb_expect.sources.human_activity import HumanActivitySource
from kb_expect.sources.human_activity.hmm import FlatHMM, forward
from kb_expect.sources.human_activity.learn import _instances, baum_welch, learn_supervised
from kb_expect.sources.human_activity.model import (
    END,
    Activity,
    ActivityModel,
    LabelledStop,
    Step,
    load_model,
)

from .helpers import write

TRUE = load_model(bundled_file("morning_routine.activities.yaml"))
NAMES = TRUE.activity_names


def wrong_numbers(m: ActivityModel) -> ActivityModel:
    u = 1 / (len(NAMES) + 1)
    acts = tuple(Activity(a.name, tuple(Step(s.location, 10.0, 5.0) for s in a.steps),
                          {**{b: u for b in NAMES}, END: u}) for a in m.activities)
    return ActivityModel(m.name, m.locations, acts, {b: 1 / len(NAMES) for b in NAMES},
                         0.7, 0.2)


def sample(seed: int, n: int = 200) -> list[list[LabelledStop]]:
    rng = np.random.default_rng(seed)
    return [TRUE.sample(rng) for _ in range(n)]


@pytest.mark.parametrize("seed", range(5))
def test_supervised_recovers_the_model(seed: int) -> None:
    data = sample(seed)
    learned = learn_supervised(wrong_numbers(TRUE), data)
    # the tolerance of an estimated probability from n draws: 4 standard errors, plus the
    # smoothing's pull (alpha = 0.1 on each of the 11 targets: at most 1.1 / n)
    leaving = Counter(a for d in data for a, _ in _instances(d))
    firsts = len(data)
    for a in NAMES:
        p = TRUE.start.get(a, 0)
        tol = 4 * math.sqrt(max(p * (1 - p), 1 / firsts) / firsts) + 1.1 / firsts
        assert abs(learned.start.get(a, 0) - p) <= tol
        n = leaving[a]
        for b in (*NAMES, END):
            got, want = learned.activity(a).next.get(b, 0), TRUE.activity(a).next.get(b, 0)
            tol = 4 * math.sqrt(max(want * (1 - want), 1 / n) / n) + 1.1 / n
            assert abs(got - want) <= tol, (a, b, got, want, tol)
            assert abs(got - want) <= 0.2  # and never far off, whatever n
        for j, (ls, ts) in enumerate(zip(learned.activity(a).steps, TRUE.activity(a).steps)):
            seen = sum(1 for d in data for x in d if x.activity == a and x.step == j)
            assert ls.location == ts.location
            assert abs(ls.dwell_mean - ts.dwell_mean) <= 4 * ts.dwell_sd / math.sqrt(seen)
    assert abs(learned.accuracy - TRUE.accuracy) <= 0.02
    assert abs(learned.skip - TRUE.skip) <= 0.02


def test_supervised_counts_by_hand(tmp_path: Path) -> None:
    tiny = load_model(write(tmp_path)[0])
    # two sequences: X0 X1 Y0 | Y0 Y1 ; alpha = 1
    seqs = [[LabelledStop("X", 0, "a", 9.0), LabelledStop("X", 1, "b", 21.0),
             LabelledStop("Y", 0, "c", 4.0)],
            [LabelledStop("Y", 0, "a", 5.0), LabelledStop("Y", 1, "c", 30.0)]]
    m = learn_supervised(tiny, seqs, alpha=1.0)
    # starts: X 1, Y 1 -> (1+1)/(2+2) each
    assert m.start == {"X": 0.5, "Y": 0.5}
    # X -> Y once; X is never last: X's row (Y 1+1, X 0+1, end 0+1) / 4
    assert m.activity("X").next == {"X": 0.25, "Y": 0.5, END: 0.25}
    # Y ends twice: (end 2+1, X 1, Y 1) / 5
    assert m.activity("Y").next == {"X": 0.2, "Y": 0.2, END: 0.6}
    # 4 of 5 stops at their step's location: (4+1)/(5+2)
    assert m.accuracy == 5 / 7
    # skip decisions (a step could be left out): entering X and Y (2 steps each), and
    # moving on from step 0 (step 1 or past it): X0->X1 no; Y0->end in sequence 1 left Y1
    # out, yes; in sequence 2 entering Y and Y0->Y1, no. 6 decisions, 1 skip: (1+1)/(6+2)
    assert m.skip == 2 / 8
    assert m.activity("Y").steps[0].dwell_mean == 4.5  # (4 + 5) / 2
    assert m.activity("X").steps[0].dwell_mean == 10.0  # seen once: the structure's


def test_a_dwell_seen_the_same_every_time_gets_the_smallest_spread(tmp_path: Path) -> None:
    tiny = load_model(write(tmp_path)[0])
    same = [[LabelledStop("Y", 0, "c", 4.0)], [LabelledStop("Y", 0, "c", 4.0)]]
    assert learn_supervised(tiny, same).activity("Y").steps[0].dwell_sd == 1e-3
    wide = learn_supervised(tiny, same, min_spread=2.5)
    assert wide.activity("Y").steps[0].dwell_sd == 2.5
    assert wide.activity("Y").steps[0].dwell_mean == 4.0


def test_baum_welch_recovers_the_model() -> None:
    data = sample(0)
    seqs = [[TRUE.locations.index(s.location) for s in d] for d in data]
    learned, history = baum_welch(wrong_numbers(TRUE), seqs)
    assert all(b >= a - 1e-6 for a, b in zip(history, history[1:]))  # EM never goes down
    assert abs(learned.accuracy - TRUE.accuracy) <= 0.03
    assert abs(learned.skip - TRUE.skip) <= 0.03
    for a in NAMES:
        assert abs(learned.start.get(a, 0) - TRUE.start.get(a, 0)) <= 0.1
    held = [[TRUE.locations.index(s.location) for s in d] for d in sample(100)]

    def loglik(m: ActivityModel) -> float:
        return sum(forward(FlatHMM.from_model(m), s)[1] for s in held)

    true_ll, learned_ll, start_ll = loglik(TRUE), loglik(learned), loglik(wrong_numbers(TRUE))
    assert abs(learned_ll - true_ll) <= 0.02 * abs(true_ll)
    assert start_ll < 1.5 * true_ll  # where it started was far worse
    HumanActivitySource(model=learned)  # a learned model runs the source


def test_bad_learning_input() -> None:
    with pytest.raises(InputError, match="sequences"):
        baum_welch(TRUE, [])
    with pytest.raises(InputError, match="sequences\\[0\\]"):
        baum_welch(TRUE, [[0, 99]])
    with pytest.raises(InputError, match="unknown activity"):
        learn_supervised(TRUE, [[LabelledStop("nap", 0, "table", 1.0)]])
    with pytest.raises(InputError, match="no step 5"):
        learn_supervised(TRUE, [[LabelledStop("eat_bread", 5, "table", 1.0)]])
    with pytest.raises(InputError, match="alpha"):
        learn_supervised(TRUE, [], alpha=-1)


@pytest.mark.parametrize("which", ["morning", "tiny"])
def test_baum_welch_optimises_the_model_the_filter_runs(which: str, tmp_path: Path) -> None:
    """The tied E-step's path terms rebuild π and A of the flattening the filter uses."""
    from kb_expect.sources.human_activity.learn import _parameters, _Terms

    model = load_model(bundled_file("morning_routine.activities.yaml")) if which == "morning" \
        else load_model(write(tmp_path)[0])
    flat = FlatHMM.from_model(model)
    pi, A = _Terms(model).matrices(*_parameters(model), model.skip)
    assert np.allclose(pi, flat.pi, rtol=0, atol=1e-15)
    assert np.allclose(A, flat.A, rtol=0, atol=1e-15)
