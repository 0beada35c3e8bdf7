"""The forward filter: hand-computed values, and hmmlearn's posteriors on random HMMs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from kb_expect.io.bundled import bundled_file
from kb_expect.sources.human_activity.hmm import FlatHMM, ForwardFilter, forward
from kb_expect.sources.human_activity.model import load_model

from .helpers import write


def test_filter_on_the_tiny_model_by_hand(tmp_path: Path) -> None:
    f = ForwardFilter(FlatHMM.from_model(load_model(write(tmp_path)[0])))
    # first stop at a: pi * B[:, a] = [0.75 * 0.8, 0, 0.25 * 0.8, 0] -> [0.75, 0, 0.25, 0]
    assert np.allclose(f.update(0), [0.75, 0, 0.25, 0])
    assert np.allclose(f.activity_probabilities(), [0.75, 0.25])
    # next states [0, 0.75, 0, 0.25]: P(a) = 0.1, P(b) = 0.75*0.8 + 0.25*0.1 = 0.625,
    # P(c) = 0.75*0.1 + 0.25*0.8 = 0.275
    assert np.allclose(f.next_symbol_probabilities(), [0.1, 0.625, 0.275])
    # dwell means 10, 20, 4, 30: 0.75*10 + 0.25*4 = 8.5
    assert math.isclose(f.expected(f.hmm.dwell_mean), 8.5)
    # then c: [0, 0.75*0.1, 0, 0.25*0.8] = [0, 0.075, 0, 0.2] -> [0, 3/11, 0, 8/11]
    assert np.allclose(f.update(2), [0, 3 / 11, 0, 8 / 11])
    # log-likelihood: log(0.8) + log(0.275)
    assert math.isclose(f.log_likelihood, math.log(0.8) + math.log(0.275))


def test_an_impossible_observation_restarts_the_filter() -> None:
    hmm = FlatHMM(np.array([1.0, 0.0]), np.array([[0.0, 1.0], [1.0, 0.0]]),
                  np.array([[1.0, 0.0], [0.0, 1.0]]))
    f = ForwardFilter(hmm)
    f.update(0)
    assert np.allclose(f.update(0), [1.0, 0.0])  # state 1 cannot emit 0: start again
    assert f.restarts == 1 and f.log_likelihood == -math.inf


def test_long_sequences_do_not_underflow() -> None:
    rng = np.random.default_rng(0)
    hmm = _random_hmm(rng, 5, 4)
    post, ll = forward(hmm, rng.integers(0, 4, size=5000).tolist())
    assert np.all(np.isfinite(post)) and np.allclose(post.sum(axis=1), 1.0)
    assert math.isfinite(ll) and ll < -1000


def _random_hmm(rng: np.random.Generator, n_states: int, n_symbols: int) -> FlatHMM:
    return FlatHMM(rng.dirichlet(np.ones(n_states)),
                   rng.dirichlet(np.ones(n_states), size=n_states),
                   rng.dirichlet(np.ones(n_symbols), size=n_states))


@pytest.mark.parametrize("seed", range(8))
def test_posteriors_equal_hmmlearn_predict_proba_on_each_prefix(seed: int) -> None:
    hmm_mod = pytest.importorskip("hmmlearn.hmm")
    rng = np.random.default_rng(seed)
    n_states, n_symbols = int(rng.integers(2, 9)), int(rng.integers(2, 7))
    hmm = _random_hmm(rng, n_states, n_symbols)
    ref = hmm_mod.CategoricalHMM(n_components=n_states, n_features=n_symbols,
                                 init_params="", params="")
    ref.startprob_, ref.transmat_, ref.emissionprob_ = hmm.pi, hmm.A, hmm.B
    obs = rng.integers(0, n_symbols, size=40)
    post, ll = forward(hmm, obs.tolist())
    for t in range(1, len(obs) + 1):
        theirs = ref.predict_proba(obs[:t].reshape(-1, 1))[-1]
        assert np.max(np.abs(post[t - 1] - theirs)) <= 1e-9
    assert math.isclose(ll, ref.score(obs.reshape(-1, 1)), rel_tol=1e-9)


def test_flattened_activity_model_equals_hmmlearn_too() -> None:
    hmm_mod = pytest.importorskip("hmmlearn.hmm")
    h = FlatHMM.from_model(load_model(bundled_file("morning_routine.activities.yaml")))
    ref = hmm_mod.CategoricalHMM(n_components=h.n_states, n_features=h.B.shape[1],
                                 init_params="", params="")
    ref.startprob_, ref.transmat_, ref.emissionprob_ = h.pi, h.A, h.B
    obs = np.array([1, 5, 1, 0, 2, 3, 0, 4, 3, 2, 6])  # one plausible morning
    post, _ = forward(h, obs.tolist())
    for t in range(1, len(obs) + 1):
        theirs = ref.predict_proba(obs[:t].reshape(-1, 1))[-1]
        assert np.max(np.abs(post[t - 1] - theirs)) <= 1e-9
