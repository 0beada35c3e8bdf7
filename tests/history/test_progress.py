"""The progress bar: silent unless on a terminal, cheap, and throttled."""

from __future__ import annotations

import io
import time

from kb_expect.runtime.progress import Progress


class FakeTerminal(io.StringIO):
    """A text stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def test_not_a_terminal_writes_nothing() -> None:
    stream = io.StringIO()
    with Progress(100, stream=stream, label="replay") as bar:
        for _ in range(100):
            bar.update()
    assert stream.getvalue() == "" and bar.count == 100 and not bar.enabled


def test_disabled_on_a_terminal_writes_nothing() -> None:
    stream = FakeTerminal()
    with Progress(None, stream=stream, enabled=False) as bar:
        bar.update(5)
    assert stream.getvalue() == ""


def test_a_terminal_shows_the_count() -> None:
    stream = FakeTerminal()
    with Progress(1234, stream=stream, label="replay") as bar:
        assert bar.enabled
        for _ in range(1234):
            bar.update()
    out = stream.getvalue()
    final = out.rstrip("\n").rsplit("\r", 1)[-1]
    assert final.startswith("replay [" + "#" * Progress.width + "]")
    assert "1,234/1,234" in final and "100%" in final
    assert out.endswith("\n")


def test_unknown_total_shows_a_counter_and_close_can_erase() -> None:
    stream = FakeTerminal()
    bar = Progress(None, stream=stream, enabled=True, leave=False)
    bar.update(41)
    bar.update()
    bar.close()
    bar.close()
    out = stream.getvalue()
    assert "41" in out and not out.endswith("\n") and out.endswith("\r")
    assert out.rsplit("\r", 2)[-2].strip() == ""    # the line was blanked


def test_redraws_are_throttled_and_updates_are_cheap() -> None:
    stream = FakeTerminal()
    bar = Progress(100_000, stream=stream)
    start = time.perf_counter()
    for _ in range(100_000):
        bar.update()
    elapsed = time.perf_counter() - start
    bar.close()
    assert elapsed < 0.05, f"100,000 updates took {elapsed * 1000:.1f} ms"
    redraws = stream.getvalue().count("\r")
    assert redraws <= 3 + 10 * elapsed + 1          # first, every 0.1 s, the total, close
    assert "100,000/100,000" in stream.getvalue()


def test_slow_updates_are_drawn() -> None:
    stream = FakeTerminal()
    bar = Progress(3, stream=stream, interval=0.01)
    for _ in range(2):
        bar.update()
        time.sleep(0.02)
    assert stream.getvalue().count("\r") == 2        # each update came after the interval
    bar.update()
    assert "3/3" in stream.getvalue()


def test_a_message_waits_for_the_bar_to_be_erased() -> None:
    stream = FakeTerminal()
    with Progress(3, stream=stream, leave=False) as bar:
        bar.update()
        bar.message("error: a.yaml: no such file")
        assert "error" not in stream.getvalue()  # not on the bar's line
        bar.update(2)
    out = stream.getvalue()
    erased, message = out.rsplit("\r", 1)
    assert "[" in erased and message == "error: a.yaml: no such file\n"
    bar.message("after")  # a closed bar: at once
    assert stream.getvalue().endswith("no such file\nafter\n")


def test_without_a_bar_a_message_is_written_at_once() -> None:
    for stream, enabled in ((io.StringIO(), None), (FakeTerminal(), False)):
        with Progress(3, stream=stream, enabled=enabled) as bar:
            bar.message("error: one")
            assert stream.getvalue() == "error: one\n"
            bar.update(3)
        assert stream.getvalue() == "error: one\n"  # and nothing of the bar
