"""Online stop detection: when a tracked person stands still, and where.

A person tracked at 10 to 30 Hz (SPEC event ``agents``) never stands perfectly still: the
tracker jitters by a few centimetres, and it loses the person now and then. The detector
turns the stream of ``(t, x, y)`` samples into *stops* with one rule and three parameters
(:class:`StopParameters`):

- **Still.** The person stands still when their centre moves no more than ``distance``
  (0.25 m) within ``window`` (0.5 s): every sample of the last ``window`` seconds lies inside
  an axis-aligned square of side ``distance / sqrt(2)`` at most, i.e. the diagonal of the
  samples' bounding box is at most ``distance``, which bounds every pairwise displacement.
  A stop is *detected* once the samples span a full window; it *begins* at the window's
  first sample (for someone slowing down that is a little before they stand: the last
  ``distance`` of the approach falls in the window).
- **Jitter.** While stopped, a sample belongs to the stop when it lies within ``distance`` of
  the stop's centre (the running mean of its samples). One that lies farther out starts a
  *departure*; the stop ends only when the person stays out for ``leave`` (0.2 s) — a single
  jittery sample never splits a stop. The stop ends at the first sample of the departure.
- **Dropouts.** A gap between two samples of at most ``max_gap`` (1 s) is bridged: the stop
  goes on if the person reappears within ``distance`` of its centre. A longer gap ends the
  stop at the last sample before it.

:meth:`StopDetector.push` takes one sample and returns what happened (``"start"``,
``"end"``, both, or nothing), so a caller reacts at the sample where a stop is known.

Examples
--------
A person walks at 1 m/s for 2 s, stands 3 s at x = 2, and walks on (15 Hz):

>>> det = StopDetector()
>>> events = []
>>> for i in range(120):
...     t = i / 15
...     x = min(t, 2.0) + max(0.0, t - 5.0)
...     events += [(kind, round(t, 2)) for kind in det.push(t, x, 0.0)]
>>> events
[('start', 2.33), ('end', 5.47)]
>>> [(round(s.start, 2), round(s.end, 2), round(s.x, 2)) for s in det.finished]
[(1.8, 5.27, 2.0)]
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from kb_expect.base.checks import check_number
from kb_expect.base.tolerances import DEFAULT_TOLERANCES

__all__ = ["Stop", "StopDetector", "StopParameters"]


@dataclass(frozen=True, slots=True)
class StopParameters:
    """The stop rule's parameters (see the module docstring).

    Attributes
    ----------
    distance:
        Metres the centre may move within ``window`` and still be standing (0.25).
    window:
        Seconds of standing still that make a stop (0.5).
    leave:
        Seconds a person must stay farther than ``distance`` from a stop's centre for the
        stop to end (0.2): shorter excursions are jitter.
    max_gap:
        Longest tracking dropout, in seconds, that does not end a stop (1.0).
    """

    distance: float = 0.25
    window: float = 0.5
    leave: float = 0.2
    max_gap: float = 1.0

    def __post_init__(self) -> None:
        for name in ("distance", "window", "leave", "max_gap"):
            check_number(getattr(self, name), f"stops.{name}", positive=True)


@dataclass(slots=True)
class Stop:
    """One stop: when it began, when it ended (``None`` while it lasts), and its centre."""

    start: float
    x: float
    y: float
    end: float | None = None
    last: float = field(default=math.nan)
    """The time of its latest sample."""
    n: int = 1

    def duration(self, t: float) -> float:
        """How long it has lasted at time ``t`` (up to its end, once ended)."""
        return (self.end if self.end is not None else t) - self.start


class StopDetector:
    """Turns ``(t, x, y)`` samples into stops, online (see the module docstring).

    Attributes
    ----------
    current:
        The stop under way, or ``None`` while the person walks.
    finished:
        The stops that ended, oldest first (the last ``keep`` of them).
    """

    __slots__ = ("params", "current", "finished", "_window", "_out_since", "_last_t")

    def __init__(self, params: StopParameters | None = None, *, keep: int = 64) -> None:
        self.params = params or StopParameters()
        self.current: Stop | None = None
        self.finished: deque[Stop] = deque(maxlen=keep)
        self._window: deque[tuple[float, float, float]] = deque()
        self._out_since: float | None = None
        self._last_t: float | None = None

    def push(self, t: float, x: float, y: float) -> tuple[str, ...]:
        """Take one sample; return ``("start",)``, ``("end",)``, ``("end", "start")`` or
        ``()``. Samples must come in time order; one at the same time as the last is
        ignored."""
        p = self.params
        last = self._last_t
        if last is not None and t <= last:
            return ()
        self._last_t = t
        happened: tuple[str, ...] = ()
        stop = self.current
        if last is not None and t - last > p.max_gap:  # a long dropout ends everything
            self._window.clear()
            if stop is not None:
                happened = self._end(stop, stop.last)
                stop = None
        if stop is not None:
            d = math.hypot(x - stop.x, y - stop.y)
            if d <= p.distance:
                if self._out_since is not None:  # back from an excursion: it was jitter
                    self._out_since = None
                    self._window.clear()
                n = stop.n + 1
                stop.x += (x - stop.x) / n
                stop.y += (y - stop.y) / n
                stop.n, stop.last = n, t
                return happened
            if self._out_since is None:
                self._out_since = t
            self._window.append((t, x, y))
            if t - self._out_since < p.leave:
                return happened
            happened = self._end(stop, self._out_since)
            # the departure's samples become the moving window
            while self._window and self._window[0][0] < self._out_since:
                self._window.popleft()
            self._out_since = None
            return happened
        return happened + self._moving(t, x, y)

    def _end(self, stop: Stop, end: float) -> tuple[str, ...]:
        stop.end = end
        self.finished.append(stop)
        self.current = None
        return ("end",)

    def _moving(self, t: float, x: float, y: float) -> tuple[str, ...]:
        p = self.params
        w = self._window
        w.append((t, x, y))
        while len(w) > 1 and w[1][0] <= t - p.window:
            w.popleft()  # keep exactly one sample at or before the window's start
        if t - w[0][0] < p.window * (1.0 - DEFAULT_TOLERANCES.time_slack):
            return ()
        xs = [s[1] for s in w]
        ys = [s[2] for s in w]
        if math.hypot(max(xs) - min(xs), max(ys) - min(ys)) > p.distance:
            return ()
        n = len(w)
        self.current = Stop(w[0][0], sum(xs) / n, sum(ys) / n, last=t, n=n)
        w.clear()
        return ("start",)
