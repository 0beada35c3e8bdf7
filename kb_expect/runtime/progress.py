"""A progress bar for long replays, without dependencies, that stays out of the way.

It writes to standard error, and only when that is a terminal (or when told to), so piped
JSON on standard output and log files never see it. Redraws are throttled to about ten a
second and the throttle costs one integer comparison on most updates, so a loop may call
:meth:`Progress.update` for every event.

Examples
--------
>>> import io
>>> quiet = io.StringIO()                  # not a terminal: nothing is written
>>> with Progress(3, stream=quiet) as bar:
...     for _ in range(3):
...         bar.update()
>>> quiet.getvalue(), bar.count
('', 3)

>>> shown = io.StringIO()
>>> with Progress(4, stream=shown, enabled=True, label="replay") as bar:
...     bar.update(4)
>>> shown.getvalue().rstrip().rsplit("\\r", 1)[-1][:16]
'replay [########'
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """A one-line progress bar (or counter, when the total is unknown).

    Parameters
    ----------
    total:
        How many steps there will be, or ``None`` to show a count and a rate only.
    stream:
        Where to draw; standard error (at construction time) by default.
    enabled:
        Whether to draw at all. ``None`` (the default) means "if ``stream`` is a terminal".
        When not enabled, nothing of the bar is written, not even by :meth:`close` (only
        the lines given to :meth:`message`).
    label:
        Text in front of the bar.
    interval:
        Least time between two redraws, in seconds.
    leave:
        On :meth:`close`, leave the final line on the screen (ending it with a newline);
        with ``False``, erase it.

    Attributes
    ----------
    count:
        Steps done so far (counted whether or not the bar is drawn).
    """

    width = 30
    """Characters of the bar between its brackets."""
    max_stride = 256
    """The most updates between two looks at the clock."""

    def __init__(self, total: int | None, *, stream: TextIO | None = None,
                 enabled: bool | None = None, label: str = "", interval: float = 0.1,
                 leave: bool = True) -> None:
        self.total = total if total is None or total > 0 else None
        self.stream: TextIO = sys.stderr if stream is None else stream
        self.enabled = _isatty(self.stream) if enabled is None else bool(enabled)
        self.label = label
        self.interval = interval
        self.leave = leave
        self.count = 0
        self._start = time.monotonic()
        self._next_time = self._start    # the first look at the clock draws
        self._checked_at: float | None = None  # when update() last read the clock
        self._stride = 1                 # updates between two looks at the clock
        # The count at which update() next reads the clock; never, when not enabled.
        self._next_check = 0 if self.enabled else sys.maxsize
        self._full_drawn = False
        self._width_drawn = 0
        self._closed = False
        self._messages: list[str] = []

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def update(self, n: int = 1) -> None:
        """Count ``n`` more steps; redraw if the last redraw is ``interval`` old, or when
        the count first reaches the total.

        Reading the clock costs more than the rest of this method, so it is read only every
        ``stride`` updates: the stride doubles (up to :attr:`max_stride`) while updates come
        much faster than redraws and drops back to 1 as soon as they slow down. When the
        bar is not enabled, an update is one addition and one comparison.
        """
        self.count += n
        if self.count < self._next_check:
            return
        if self._closed:
            self._next_check = sys.maxsize
            return
        now = time.monotonic()
        if self._checked_at is not None:
            gap = now - self._checked_at
            if gap > self.interval / 10:
                self._stride = 1
            elif gap < self.interval / 100 and self._stride < self.max_stride:
                self._stride *= 2
        self._checked_at = now
        self._next_check = self.count + self._stride
        total = self.total
        if total is not None and self.count < total:
            self._next_check = min(self._next_check, total)
        reached = total is not None and self.count >= total and not self._full_drawn
        if now >= self._next_time or reached:
            self._full_drawn = self._full_drawn or reached
            self._draw(now)
            self._next_time = now + self.interval

    def message(self, text: str) -> None:
        """Write ``text`` as a line of its own on the bar's stream (an input's error, say):
        at once when no bar is drawn (not enabled, or closed); while one is, after
        :meth:`close` has ended or erased it, so that a message never lands on the bar's
        line and the bar is not drawn again below it."""
        if self.enabled and not self._closed:
            self._messages.append(text)
        else:
            print(text, file=self.stream, flush=True)

    def _text(self, now: float) -> str:
        elapsed = now - self._start
        # A rate over the first instants says nothing; show it after one interval.
        rate = f" {self.count / elapsed:,.0f}/s" if elapsed >= self.interval else ""
        head = f"{self.label} " if self.label else ""
        if self.total is None:
            return f"{head}{self.count:,}{rate}"
        frac = min(max(self.count / self.total, 0.0), 1.0)
        filled = int(frac * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        return f"{head}[{bar}] {self.count:,}/{self.total:,} {frac:4.0%}{rate}"

    def _draw(self, now: float) -> None:
        text = self._text(now)
        pad = " " * max(self._width_drawn - len(text), 0)  # erase what a longer line left
        self.stream.write("\r" + text + pad)
        self.stream.flush()
        self._width_drawn = len(text)

    def close(self) -> None:
        """Draw the final state and end the line (or erase it, with ``leave=False``), then
        write the lines kept by :meth:`message`. Closing twice, or closing a bar that is not
        enabled, writes nothing."""
        if self._closed:
            return
        self._closed = True
        if not self.enabled:
            return
        if self.leave:
            self._draw(time.monotonic())
            self.stream.write("\n")
        elif self._width_drawn:
            self.stream.write("\r" + " " * self._width_drawn + "\r")
        for text in self._messages:
            self.stream.write(text + "\n")
        self._messages.clear()
        self.stream.flush()


def _isatty(stream: TextIO) -> bool:
    """Whether ``stream`` is a terminal; ``False`` for a closed or unusual stream."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False
