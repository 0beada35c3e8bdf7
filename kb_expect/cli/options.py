"""The arguments that the commands running sources on a world share: ``WORLD``,
``--source`` and ``--mesh-root``, and the :class:`~kb_expect.runtime.session.Session` they
describe.

``kb-expect expectations``, ``check`` and ``replay`` add them with :func:`add_world` and
:func:`add_sources` (in that order around their own options, so each command's ``--help``
reads world, own options, sources) and run on :func:`open_session`. ``--format`` is every
command's, plug-ins' included: :func:`kb_expect.plugins.commands.add_format`.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the runtime is imported when a command runs, not when the parser is built
    from kb_expect.runtime.alerts import AlertRule
    from kb_expect.runtime.session import Session

__all__ = ["add_world", "add_sources", "open_session"]


def add_world(parser: argparse.ArgumentParser) -> None:
    """The positional ``WORLD``: a world file, or a bundled world's name."""
    parser.add_argument("world", metavar="WORLD",
                        help="the world file (YAML or JSON), or the name of a bundled world "
                             "(kb-expect worlds)")


def add_sources(parser: argparse.ArgumentParser) -> None:
    """``--source NAME`` (repeatable) and ``--mesh-root DIR`` (repeatable)."""
    parser.add_argument("--source", action="append", metavar="NAME",
                        help="use this source (repeatable; default: every available one)")
    parser.add_argument("--mesh-root", action="append", metavar="DIR",
                        help="another folder mesh files may come from")


def open_session(args: argparse.Namespace, *, alerts: Iterable[AlertRule] = ()) -> Session:
    """The session that ``args.world``, ``args.source`` and ``args.mesh_root`` describe
    (with the threshold ``alerts``): the world loaded (a path, else a bundled world's
    name), then the sources made (those named, default every available one). Use it in a
    ``with`` block, so the sources are closed however the command ends."""
    from kb_expect.runtime.session import Session

    return Session(args.world, args.source or None, mesh_roots=args.mesh_root or (),
                   alerts=alerts)
