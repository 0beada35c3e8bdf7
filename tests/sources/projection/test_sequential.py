"""Sequential sampling: the stopping rule, its error bound, and what the projection reports.

The rule itself is tested with Bernoulli draws of a known probability (thousands of runs,
no physics); the projection with a cube on a table edge, whose probability of falling is
known: 0 well inside, 1 well past, and about 0.47 with its centre of mass right above the
edge (measured with 256 samples), where the noise decides.
"""

from __future__ import annotations

from fractions import Fraction
from math import comb
from pathlib import Path

import numpy as np
import pytest

from kb_expect.io.world import load_world

from .helpers import body, write_world

pytest.importorskip("pybullet")

from kb_expect.sources.projection import ProjectionConfig  # noqa: E402
from kb_expect.sources.projection.rollout import project_scene  # noqa: E402
from kb_expect.sources.projection.sequential import (  # noqa: E402
    binomial_cdf,
    clear,
    look_level,
    rounds,
    sample,
)

EDGE = 0.5  # the table below ends at x = 0.5
EDGE_P = 0.47  # the cube's p_moved with its centre of mass right above the edge


def test_the_binomial_distribution_is_exact() -> None:
    for n in (1, 5, 8, 16, 30):
        for p in (Fraction(1, 10), Fraction(1, 2), Fraction(9, 10)):
            for k in range(n + 1):
                exact = sum(comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(k + 1))
                assert binomial_cdf(k, n, float(p)) == pytest.approx(float(exact), rel=1e-9)
    assert binomial_cdf(-1, 8, 0.5) == 0.0 and binomial_cdf(8, 8, 0.5) == 1.0
    # large n (the samples limit) in logarithms: P(X ≤ n/2) = 1/2 + P(X = n/2)/2
    middle = comb(10_000, 5_000) / 2 ** 10_000
    assert binomial_cdf(5_000, 10_000, 0.5) == pytest.approx(0.5 + middle / 2, rel=1e-9)


def test_a_unanimous_first_round_is_clear_and_one_dissent_is_not() -> None:
    first = look_level(1, 0.01)
    assert first == 0.005
    assert clear(0, 8, 0.5, first) and clear(8, 8, 0.5, first)
    assert not clear(1, 8, 0.5, first) and not clear(7, 8, 0.5, first)
    second = look_level(2, 0.01)  # after 16: at most 2 on one side (P = 0.0021)
    assert clear(2, 16, 0.5, second) and clear(14, 16, 0.5, second)
    assert not clear(3, 16, 0.5, second) and not clear(13, 16, 0.5, second)
    # another threshold: 8 of 8 does not show p ≥ 0.9, 7 of 8 shows p < 1
    assert not clear(8, 8, 0.9, first) and clear(7, 8, 1.0, first)


def test_the_rounds_end_at_the_maximum_and_spend_less_than_the_error() -> None:
    assert rounds(16, 8) == [8, 16] and rounds(17, 8) == [8, 16, 17]
    assert rounds(1, 8) == [1] and rounds(8, 8) == [8]
    assert sum(look_level(i, 0.01) for i in range(1, 200)) < 0.01


def _runs(p: np.ndarray, trials: int, samples: int, seed: int,
          error: float) -> tuple[np.ndarray, np.ndarray]:
    """``trials`` sequential samplings of bodies that move with probabilities ``p``: the
    rollouts used and the estimates of each."""
    rng = np.random.default_rng(seed)
    used, estimates = [], []
    for _ in range(trials):
        draws = rng.random((samples, len(p))) < p

        def run(first: int, end: int, draws: np.ndarray = draws) -> list[list[bool]]:
            return draws[first:end].tolist()  # type: ignore[no-any-return]

        n = sample(run, samples, 8, 0.5, error)
        used.append(n)
        estimates.append(draws[:n].mean(axis=0))
    return np.array(used), np.array(estimates)


@pytest.mark.parametrize("p", [0.3, 0.45, 0.49, 0.5, 0.55, 0.7])
def test_stopping_early_on_the_wrong_side_is_rarer_than_the_bound(p: float) -> None:
    trials, error = 10_000, 0.01
    used, estimates = _runs(np.array([p]), trials, 48, seed=int(p * 1000), error=error)
    early = used < 48
    wrong = (estimates[:, 0] >= 0.5) != (p >= 0.5)
    assert (early & wrong).sum() <= error * trials  # the bound itself, with no slack


@pytest.mark.parametrize("p", [0.02, 0.11, 0.3, 0.5, 0.7, 0.89])
def test_the_estimate_is_off_by_no_more_than_the_stated_bias(p: float) -> None:
    # 8 then 16: stopping at 8 when they agree pulls the mean towards 0 or 1 by
    # p(1 - p)(p^7 - (1 - p)^7) / 2, at most 0.022 (p = 1/9), a fifth of the spread of a
    # 16-sample estimate (0.11 at p = 0.3)
    trials = 20_000
    _, estimates = _runs(np.array([p]), trials, 16, seed=int(p * 100) + 7, error=0.01)
    bias = p * (1 - p) * (p ** 7 - (1 - p) ** 7) / 2
    assert abs(bias) <= 0.022
    spread = np.sqrt(p * (1 - p) / 16 / trials)
    assert abs(estimates[:, 0].mean() - (p + bias)) < 4 * spread + 1e-4


def test_clear_scenes_stop_after_the_first_round_and_close_ones_run_to_the_end() -> None:
    used, estimates = _runs(np.array([0.0, 1.0, 0.0]), 200, 16, seed=1, error=0.01)
    assert (used == 8).all() and (estimates == [0.0, 1.0, 0.0]).all()
    used, _ = _runs(np.array([0.02, 0.98]), 2000, 16, seed=2, error=0.01)
    assert 0.6 < (used == 8).mean() < 0.8  # 0.98^16 = 72 % of them unanimous
    used, _ = _runs(np.array([0.5]), 2000, 16, seed=3, error=0.01)
    assert (used == 16).mean() > 0.98  # 2 × 0.5^8 = 0.8 % stop early
    used, _ = _runs(np.array([0.0]), 50, 16, seed=4, error=0.0)
    assert (used == 16).all()  # no error allowed: every sample runs


def test_every_round_is_asked_for_once_and_in_order() -> None:
    asked: list[tuple[int, int]] = []

    def run(first: int, end: int) -> list[list[bool]]:
        asked.append((first, end))
        return [[k % 2 == 0] for k in range(first, end)]  # never unanimous

    assert sample(run, 20, 8, 0.5, 0.01) == 20
    assert asked == [(0, 8), (8, 16), (16, 20)]
    with pytest.raises(ValueError, match="asked for 8"):
        sample(lambda first, end: [[True]], 16, 8, 0.5, 0.01)


def _edge_cube(tmp_path: Path, x: float) -> list:  # type: ignore[type-arg]
    table = {"id": "table_1", "type": "Table", "pose": {"position": [0.0, 0.0, 0.4]},
             "shape": {"box": {"size": [1.0, 1.0, 0.8]}}, "mass": 0}
    cube = body("box_1", "Box", [x, 0.0, 0.85], {"box": {"size": [0.1, 0.1, 0.1]}}, 0.2, 0.5)
    return load_world(write_world(tmp_path, [table, cube], f"edge_{x:g}")).entities()


@pytest.mark.parametrize(("x", "falls"), [(EDGE - 0.05, False), (EDGE + 0.05, True)])
def test_far_from_the_line_eight_samples_decide(tmp_path: Path, x: float,
                                                 falls: bool) -> None:
    entities = _edge_cube(tmp_path, x)
    for seed in range(6):
        projection = project_scene(entities, ProjectionConfig(seed=seed))
        assert projection.samples_used == 8
        assert projection.p_moved == {"box_1": 1.0 if falls else 0.0}
        line = projection.to_line("edge")
        assert (line["samples"], line["samples_used"]) == (16, 8)


def test_near_the_line_all_samples_run_and_the_estimate_is_honest(tmp_path: Path) -> None:
    entities = _edge_cube(tmp_path, EDGE)
    reference = project_scene(entities, ProjectionConfig(samples=256, seed=99))
    assert reference.samples_used == 256
    assert abs(reference.p_moved["box_1"] - EDGE_P) < 0.08
    used, estimates = [], []
    for seed in range(20):
        projection = project_scene(entities, ProjectionConfig(seed=seed))
        used.append(projection.samples_used)
        estimates.append(projection.p_moved["box_1"])
    # each seed stops early with probability 0.47^8 + 0.53^8 < 1 %
    assert sum(n < 16 for n in used) <= 1
    assert abs(float(np.mean(estimates)) - reference.p_moved["box_1"]) < 0.08


def test_min_samples_and_decision_error_turn_it_off(tmp_path: Path) -> None:
    entities = _edge_cube(tmp_path, EDGE - 0.05)
    assert project_scene(entities, ProjectionConfig(min_samples=16)).samples_used == 16
    assert project_scene(entities, ProjectionConfig(decision_error=0.0)).samples_used == 16
    assert project_scene(entities, ProjectionConfig(samples=5)).samples_used == 5
