"""The client's parser of Server-Sent Events, on real stream text: every line ending, text cut
at every position, comments, ids that persist, retry, and events without data."""

from __future__ import annotations

import json

from hypothesis import given
from hypothesis import strategies as st

from kb_expect.client import SSEEvent, SSEParser

STREAM = (
    ": kb-expect stream of scene kitchen\n"
    "retry: 1500\n"
    "\n"
    "event: snapshot\n"
    "id: 1\n"
    'data: {"t": 0.0, "normality": 1.0, "violations": []}\n'
    "\n"
    ": keep-alive\n"
    "\n"
    "event: alert\n"
    'data: {"t": 2.5, "state": "raised"}\n'
    "\n"
    "event: snapshot\n"
    "id: 2\n"
    'data: {"t": 2.5, "normality": 0.71,\n'
    'data:  "violations": ["naive_physics:supported(cup_1)"]}\n'
    "\n"
)

EXPECTED = [
    SSEEvent("snapshot", '{"t": 0.0, "normality": 1.0, "violations": []}', "1"),
    SSEEvent("alert", '{"t": 2.5, "state": "raised"}', "1"),
    SSEEvent("snapshot", '{"t": 2.5, "normality": 0.71,\n "violations": '
             '["naive_physics:supported(cup_1)"]}', "2"),
]


def test_a_whole_stream_gives_its_events_in_order() -> None:
    parser = SSEParser()
    assert parser.feed(STREAM) == EXPECTED
    assert parser.last_event_id == "2"
    assert parser.retry == 1500
    assert json.loads(EXPECTED[2].data)["violations"] == ["naive_physics:supported(cup_1)"]


def test_every_line_ending_reads_the_same() -> None:
    for ending in ("\r\n", "\r"):
        parser = SSEParser()
        assert parser.feed(STREAM.replace("\n", ending)) == EXPECTED, repr(ending)


def test_text_cut_at_every_position_gives_the_same_events() -> None:
    crlf = STREAM.replace("\n", "\r\n")  # cuts between CR and LF are the hard ones
    for text in (STREAM, crlf):
        for cut in range(len(text) + 1):
            parser = SSEParser()
            got = parser.feed(text[:cut]) + parser.feed(text[cut:])
            assert got == EXPECTED, (cut, text[max(0, cut - 5):cut + 5])


@given(st.lists(st.integers(min_value=0, max_value=len(STREAM)), max_size=12))
def test_text_cut_anywhere_any_number_of_times(cuts: list[int]) -> None:
    text = STREAM.replace("\n", "\r\n")
    bounds = [0, *sorted(c * 2 for c in cuts if c * 2 <= len(text)), len(text)]
    parser = SSEParser()
    got = [e for a, b in zip(bounds, bounds[1:]) for e in parser.feed(text[a:b])]
    assert got == EXPECTED


def test_an_incomplete_event_waits_for_its_blank_line() -> None:
    parser = SSEParser()
    assert parser.feed('event: snapshot\nid: 9\ndata: {"t": 1}\n') == []
    assert parser.feed("\n") == [SSEEvent("snapshot", '{"t": 1}', "9")]


def test_fields_as_the_standard_reads_them() -> None:
    parser = SSEParser()
    text = ("data:no space\n\n"            # the space after the colon is optional
            "data:  two spaces\n\n"        # only the first one is dropped
            "data\n\n"                     # a field name alone: an empty value
            "event: ignored\n\n"           # no data: dropped, and its type forgotten
            "id: 5\nunknown: x\nretry: soon\ndata: d\n\n"  # unknown field, bad retry: ignored
            "id: a\0b\ndata: e\n\n")       # an id with NUL is ignored
    assert parser.feed(text) == [
        SSEEvent("message", "no space", None),
        SSEEvent("message", " two spaces", None),
        SSEEvent("message", "", None),
        SSEEvent("message", "d", "5"),
        SSEEvent("message", "e", "5"),
    ]
    assert parser.retry is None


def test_a_byte_order_mark_opens_the_stream_only() -> None:
    parser = SSEParser()
    assert parser.feed("\ufeffdata: x\n\n") == [SSEEvent("message", "x", None)]
    assert parser.feed("\ufeffdata: y\n\n") == []  # later, it is part of a field name
