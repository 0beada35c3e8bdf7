"""The argument parser of ``kb-expect``, whose errors are one line.

argparse answers a bad command line by printing the whole usage (six lines for
``project``) and exiting; the :class:`Parser` here raises :func:`usage_error` instead, an
:class:`~kb_expect.errors.InputError` whose field is the option or argument it is about,
which :func:`kb_expect.cli.main.main` prints as one ``error:`` line with status 2.
"""

from __future__ import annotations

import argparse
import re
from typing import NoReturn

from kb_expect.errors import InputError

__all__ = ["Parser", "usage_error", "one_line", "SHOWN"]

SHOWN = 300
"""At most this many characters of a message go on the one line (the rest is elided)."""


def one_line(text: str, limit: int | None = None) -> str:
    """``text`` on one line: line breaks (and other control characters) escaped, and
    shortened in the middle to ``limit`` characters when given.

    >>> one_line("two\\nlines")
    'two\\\\nlines'
    >>> one_line("x" * 1000, 300)[236:245], len(one_line("x" * 1000, 300)) <= 300
    ('xxxx ... ', True)
    """
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text.strip())
    if limit is not None and len(text) > limit:
        text = f"{text[:limit - 60]} ... {text[-50:]}"
    return text


_ARGUMENT = re.compile(r"argument (?P<name>[^:]+): (?P<what>.*)", re.S)
_CHOICES = re.compile(r"\(choose from (?P<choices>.*)\)$", re.S)


def usage_error(message: str) -> InputError:
    """argparse's error ``message`` as an :class:`InputError` whose field is the option or
    argument it is about, so that it renders as one line ``<name>: <what is wrong>``.

    >>> usage_error("argument --samples: invalid int value: 'many'").render()
    "--samples: invalid int value: 'many'"
    >>> usage_error("the following arguments are required: WORLD").render()
    'WORLD: is required'
    >>> usage_error("argument --format: invalid choice: 'xml' (choose from 'json', 'text')"
    ...             ).render()
    "--format: invalid choice: 'xml' (choose from json, text)"
    >>> usage_error("unrecognized arguments: --nope").render()
    '--nope: unknown option'
    """
    field: str | None = None
    what = message
    if m := _ARGUMENT.fullmatch(message):
        field, what = m["name"], m["what"]
    elif message.startswith(prefix := "the following arguments are required: "):
        field = message[len(prefix):]
        what = "are required" if ", " in field else "is required"
    elif message.startswith(prefix := "unrecognized arguments: "):
        extra = message[len(prefix):].split(" ")
        options = all(a.startswith("-") for a in extra)
        field = ", ".join(extra)
        what = ("unknown option" if options else "unexpected argument") + \
            ("s" if len(extra) > 1 else "")
    if m := _CHOICES.search(what):  # the choices without their quotes, as --help shows them
        choices = ", ".join(c.strip().strip("'") for c in m["choices"].split(","))
        what = f"{what[:m.start()]}(choose from {choices})"
    return InputError(one_line(what, SHOWN),
                      field=None if field is None else one_line(field, SHOWN))


class Parser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors are exceptions, not usage text.

    Sub-parsers are made of the same class (``add_subparsers(parser_class=Parser)``), so
    every command behaves the same, the plug-ins' too. ``--help`` and ``--version`` still
    print and exit 0.
    """

    def error(self, message: str) -> NoReturn:
        raise usage_error(message)
