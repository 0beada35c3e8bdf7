"""The online stop detector on synthetic trajectories whose stops are known.

The trajectory (15 Hz, Gaussian jitter σ 2 cm): standing at (0, 0) from t = 0 to 3 s,
walking at 1 m/s along x to (3, 0), arriving at t = 6 s, standing there to t = 12 s.
By hand: stop 1 begins at the first sample (t = 0) and ends at the first sample more than
0.25 m from its centre (≈ 0) that the person does not come back from: x = t − 3 > 0.25
from t = 3.25, i.e. the sample at 49/15 = 3.267 s (jitter may move it by a sample).
Stop 2 begins at the start of the first 0.5 s window whose positions span ≤ 0.25 m: the
window [t − 0.5, t] spans 3 − (t − 0.5 − 3) = 6.5 − t ≤ 0.25 from t = 6.25, so it
begins at ≈ 5.75 s and is detected at ≈ 6.25 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kb_expect.errors import InputError
from kb_expect.sources.human_activity.stops import StopDetector, StopParameters

RATE = 15.0


def walk(rng: np.random.Generator, *, jitter: float = 0.02, drop: tuple[float, float] | None
         = None, spike_at: float | None = None, end: float = 12.0
         ) -> list[tuple[float, float, float]]:
    out = []
    for k in range(int(end * RATE) + 1):
        t = k / RATE
        x = 0.0 if t <= 3.0 else min(3.0, t - 3.0)
        if drop is not None and drop[0] <= t < drop[1]:
            continue
        if spike_at is not None and abs(t - spike_at) < 0.5 / RATE:
            x += 0.4  # one wild sample
        out.append((t, x + rng.normal(0, jitter), rng.normal(0, jitter)))
    return out


def run(samples: list[tuple[float, float, float]], params: StopParameters | None = None
        ) -> tuple[StopDetector, list[tuple[str, float]]]:
    det = StopDetector(params)
    events = [(kind, t) for t, x, y in samples for kind in det.push(t, x, y)]
    return det, events


def test_two_known_stops_with_jitter() -> None:
    det, events = run(walk(np.random.default_rng(1)))
    assert [k for k, _ in events] == ["start", "end", "start"]
    first = det.finished[0]
    assert first.start == 0.0
    assert 3.2 <= first.end <= 3.34
    assert abs(first.x) < 0.02 and abs(first.y) < 0.02
    second = det.current
    assert second is not None and second.end is None
    assert 5.6 <= second.start <= 5.9
    assert 6.1 <= events[2][1] <= 6.4  # detected a window after it began
    assert abs(second.x - 3.0) < 0.05


def test_a_dropout_does_not_split_a_stop() -> None:
    det, events = run(walk(np.random.default_rng(2), drop=(7.0, 7.8)))
    assert [k for k, _ in events] == ["start", "end", "start"]
    assert det.current is not None and det.current.last == 12.0


def test_a_single_wild_sample_does_not_split_a_stop() -> None:
    det, events = run(walk(np.random.default_rng(3), spike_at=9.0))
    assert [k for k, _ in events] == ["start", "end", "start"]


def test_a_long_dropout_ends_the_stop_at_its_last_sample() -> None:
    det, events = run(walk(np.random.default_rng(4), drop=(8.0, 9.5)))
    # the gap (> 1 s) ends stop 2 at the sample before it; the person, still there, makes
    # a new stop half a second after they are seen again
    assert [k for k, _ in events] == ["start", "end", "start", "end", "start"]
    assert math.isclose(det.finished[1].end, 119 / RATE)
    assert 9.5 <= det.current.start <= 9.6


def test_parameters_are_honoured() -> None:
    # a 2 s window: the span 3 - (t - 2 - 3) = 8 - t is <= 0.25 from t = 7.75, so the stop
    # is detected then, and begins at the window's start, 5.75 s, as with 0.5 s
    det, events = run(walk(np.random.default_rng(5)), StopParameters(window=2.0))
    assert 7.6 <= events[-1][1] <= 7.9
    assert 5.6 <= det.current.start <= 5.9
    # 0.4 m (walking covers 0.5 m in 0.5 s, so it is still no stop): stop 1 ends at
    # x = t - 3 > 0.4, t = 3.4; 6.5 - t <= 0.4 from t = 6.1, beginning at 5.6 s
    det, events = run(walk(np.random.default_rng(5)), StopParameters(distance=0.4))
    assert [k for k, _ in events] == ["start", "end", "start"]
    assert 3.38 <= det.finished[0].end <= 3.5
    assert 6.0 <= events[-1][1] <= 6.2
    assert 5.5 <= det.current.start <= 5.7


def test_walking_never_stops() -> None:
    det = StopDetector()
    assert not [k for i in range(300) for k in det.push(i / 30, i / 30, 0.0)]


def test_bad_parameters_name_the_field() -> None:
    with pytest.raises(InputError, match="stops.distance"):
        StopParameters(distance=0)
    with pytest.raises(InputError, match="stops.window"):
        StopParameters(window=float("nan"))
