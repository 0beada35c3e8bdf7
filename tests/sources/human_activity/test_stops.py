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
from kb_expect.sources.human_activity.stops import Stop, StopDetector, StopParameters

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


# -- the ``leave`` rule, at exact times ----------------------------------------------------------
#
# 128 Hz: every sample time k/128 is exact in binary, so "out for ``leave``" is decided by the
# rule, not by rounding. The person stands at the origin from t = 0 (a stop, detected at
# 0.5 s), goes 1 m away (far beyond ``distance``) at t = 2 for some samples, comes back and
# stands there to t = 4. An excursion of n samples is out for (n − 1)/128 s when its last
# sample arrives: with ``leave`` = 0.2 that is 25/128 = 0.195 s < 0.2 for n = 26 (jitter, one
# stop) and 26/128 = 0.203 s ≥ 0.2 for n = 27 (the stop ends, at the excursion's first
# sample, t = 2, and a new one starts once the person has stood half a second at home).

FAST = 128


def excursions(*plan: tuple[str, int], end: float = 4.0) -> list[tuple[float, float, float]]:
    """Samples at ``FAST`` Hz: home (0, 0) until t = 2, then ``plan``'s legs in turn
    (``("out", n)``: n samples at (1, 0); ``("home", n)``: n at the origin), then home to
    ``end``."""
    out = [(k / FAST, 0.0, 0.0) for k in range(2 * FAST)]
    for where, count in plan:
        for _ in range(count):
            out.append((len(out) / FAST, 1.0 if where == "out" else 0.0, 0.0))
    while len(out) <= end * FAST:
        out.append((len(out) / FAST, 0.0, 0.0))
    return out


def test_an_excursion_shorter_than_leave_is_jitter() -> None:
    det, events = run(excursions(("out", 26)))
    assert events == [("start", 0.5)]
    stop = det.current
    assert stop is not None and stop.start == 0.0 and stop.last == 4.0
    # the excursion's samples are not part of the stop: its centre stays at home, and it
    # counts every sample but those 26
    assert (stop.x, stop.y) == (0.0, 0.0)
    assert stop.n == 4 * FAST + 1 - 26


def test_an_excursion_as_long_as_leave_ends_the_stop_where_it_began() -> None:
    det, events = run(excursions(("out", 27)))
    assert [k for k, _ in events] == ["start", "end", "start"]
    assert events[1] == ("end", 2.0 + 26 / FAST)  # known at the excursion's 27th sample
    assert det.finished[0].end == 2.0              # ended at its first
    # home again at 2 + 27/128; the window must first shed the excursion's samples
    back = 2.0 + 27 / FAST
    assert det.current is not None and det.current.start == back
    assert events[2] == ("start", back + 0.5)


def test_two_short_excursions_in_a_row_are_still_jitter() -> None:
    # out 20, home 1, out 20: 41 samples away in all, but never 0.2 s at once
    det, events = run(excursions(("out", 20), ("home", 1), ("out", 20)))
    assert events == [("start", 0.5)]
    assert det.current is not None and det.current.n == 4 * FAST + 1 - 40


@pytest.mark.parametrize("leave, jitter, departs", [
    (0.25, 32, 33),   # out exactly 0.25 s ends it: 32/128 is exactly 0.25
    (0.05, 7, 8),     # 6/128 = 0.047 < 0.05 <= 7/128
    (0.5, 64, 65),
])
def test_leave_is_honoured_to_the_sample(leave: float, jitter: int, departs: int) -> None:
    params = StopParameters(leave=leave)
    _, events = run(excursions(("out", jitter)), params)
    assert [k for k, _ in events] == ["start"]
    det, events = run(excursions(("out", departs)), params)
    assert [k for k, _ in events] == ["start", "end", "start"]
    assert det.finished[0].end == 2.0


# -- edge cases, each found by mutation testing (mutation/README.md) -----------------------------


def stand(det: StopDetector, x: float, y: float, start: float, seconds: float,
          rate: float = FAST) -> list[tuple[str, float]]:
    """Feed ``seconds`` of samples at ``(x, y)`` from ``start`` at ``rate`` Hz."""
    events = []
    for k in range(int(seconds * rate)):
        t = start + k / rate
        events += [(kind, t) for kind in det.push(t, x, y)]
    return events


def test_the_centre_and_the_distance_are_measured_in_y_too() -> None:
    # standing at y = 5 is a stop centred there; walking along y is never one, and walking
    # off along y ends it
    det = StopDetector()
    events = stand(det, 0.0, 5.0, 0.0, 2.0)
    assert events == [("start", 0.5)]
    assert det.current is not None and (det.current.x, det.current.y) == (0.0, 5.0)
    for k in range(64):  # 1 m/s along y for half a second
        det.push(2.0 + k / FAST, 0.0, 5.0 + k / FAST)
    assert det.current is None and det.finished[-1].end is not None
    walker = StopDetector()
    assert not [k for i in range(300) for k in walker.push(i / 30, 0.0, i / 30)]


def test_a_window_spanning_exactly_the_distance_is_still() -> None:
    # samples alternating 0 and 0.25 m apart: the bounding box's diagonal is exactly 0.25
    det = StopDetector()
    events = [(kind, k / FAST) for k in range(FAST // 2 + 1)
              for kind in det.push(k / FAST, 0.25 * (k % 2), 0.0)]
    assert events == [("start", 0.5)]
    stop = det.current
    # it began at the window's first sample; its latest is the one that completed it
    assert stop is not None and stop.start == 0.0 and stop.last == 0.5
    assert stop.n == 65 and stop.x == pytest.approx(0.25 * 32 / 65)


def test_a_window_short_of_full_by_the_rounding_slack_is_full() -> None:
    # "spans a full window" allows a relative 1e-9 for rounding: 0.5 · (1 − 1e-9) is full,
    # less is not
    full = 0.5 * (1.0 - 1e-9)
    det = StopDetector()
    assert det.push(0.0, 0.0, 0.0) == () and det.push(full / 2, 0.0, 0.0) == ()
    assert det.push(full, 0.0, 0.0) == ("start",)
    det = StopDetector()
    det.push(0.0, 0.0, 0.0)
    assert det.push(0.4999999, 0.0, 0.0) == ()


def test_a_sample_exactly_at_the_distance_belongs_to_the_stop() -> None:
    det = StopDetector()
    stand(det, 0.0, 0.0, 0.0, 1.0)
    stop = det.current
    assert stop is not None and (stop.x, stop.n) == (0.0, 128 - 64 + 1 + 63)
    n = stop.n
    assert det.push(1.0, 0.25, 0.0) == ()  # exactly 0.25 m from the centre: in the stop
    assert stop.n == n + 1 and stop.x == 0.25 / (n + 1)


def test_a_sample_at_the_time_of_the_last_is_ignored() -> None:
    det = StopDetector()
    stand(det, 0.0, 0.0, 0.0, 1.0)
    stop = det.current
    assert stop is not None
    n, last = stop.n, stop.last
    assert det.push(last, 0.1, 0.0) == ()
    assert (stop.n, stop.x, stop.last) == (n, 0.0, last)
    assert det.push(last - 0.5, 0.1, 0.0) == ()  # earlier than the last: ignored too
    assert (stop.n, stop.x, stop.last) == (n, 0.0, last)


def test_a_gap_of_exactly_max_gap_is_bridged() -> None:
    det = StopDetector()
    stand(det, 0.0, 0.0, 0.0, 1.0)
    last = det.current.last  # type: ignore[union-attr]
    assert det.push(last + 1.0, 0.0, 0.0) == ()       # a gap of exactly 1 s: bridged
    assert det.current is not None and det.current.last == last + 1.0
    assert det.push(last + 2.0 + 1 / 16, 0.0, 0.0) == ("end",)  # 1.0625 s: ends it
    assert det.finished[-1].end == last + 1.0


def test_leaving_at_once_after_a_stop_is_detected() -> None:
    # the person goes on at the very sample after each stop is detected, four times: each
    # departure is timed from its own first sample, whatever came before it
    det = StopDetector()
    t, kinds = 0.0, []
    for x in (0.0, 2.0, 4.0, 6.0):
        for _ in range(4 * FAST):  # until the stop here is detected
            got = det.push(t, x, 0.0)
            kinds += got
            t += 1 / FAST
            if "start" in got:
                break
    assert kinds == ["start", "end", "start", "end", "start", "end", "start"]
    # each stop ended at the first sample of the departure, where the next one began
    stops = [*det.finished, det.current]
    assert [s.end for s in stops[:-1]] == [s.start for s in stops[1:]]  # type: ignore[union-attr]


def test_a_departure_that_stands_still_at_once_is_the_next_stop() -> None:
    # home until t = 2, then at (1, 0) for good: stop 1 ends at 2.0; the departure's samples
    # are the moving window, so stop 2 begins at 2.0 too and is detected at 2.5
    det = StopDetector()
    samples = [(k / FAST, 0.0 if k < 2 * FAST else 1.0, 0.0) for k in range(4 * FAST)]
    events = [(kind, t) for t, x, y in samples for kind in det.push(t, x, y)]
    assert events == [("start", 0.5), ("end", 2.0 + 26 / FAST), ("start", 2.5)]
    assert det.finished[0].end == 2.0
    assert det.current is not None and det.current.start == 2.0 and det.current.x == 1.0


def test_only_the_last_keep_stops_are_kept() -> None:
    # 70 stops, a metre apart, a second each: the detector keeps the latest 64 by default
    det = StopDetector()
    for i in range(70):
        stand(det, float(i), 0.0, float(i), 1.0, rate=16)
    assert len(det.finished) == 64
    assert round(det.finished[0].x) == 5 and round(det.finished[-1].x) == 68
    few = StopDetector(keep=3)
    for i in range(5):
        stand(few, float(i), 0.0, float(i), 1.0, rate=16)
    assert [round(s.x) for s in few.finished] == [1, 2, 3]


def test_a_stop_lasts_to_its_end_or_to_now() -> None:
    ongoing = Stop(start=2.0, x=0.0, y=0.0)
    assert ongoing.duration(5.5) == 3.5
    ended = Stop(start=2.0, x=0.0, y=0.0, end=4.0)
    assert ended.duration(10.0) == 2.0

