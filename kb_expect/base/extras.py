"""Optional dependencies: import one lazily, or fail with the extra that installs it.

The core needs only numpy, networkx and PyYAML. Everything heavier (python-fcl, PyBullet,
rdflib, matplotlib) is an *extra*, imported where it is first needed through
:func:`require`, whose error names the ``pip install 'kb-expect[<extra>]'`` that fixes it.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
from collections.abc import Iterator
from typing import Any, TextIO

from kb_expect.errors import MissingExtraError

__all__ = ["require", "load_pybullet", "stdout_muted"]


def require(module: str, extra: str) -> object:
    """Import an optional dependency, or raise :class:`MissingExtraError` naming the extra.

    >>> require("math", "core").__name__
    'math'
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(f"{module} is not installed ({exc}); "
                                f"pip install 'kb-expect[{extra}]'") from None


@contextlib.contextmanager
def _to_devnull(fd: int, stream: TextIO) -> Iterator[None]:
    """File descriptor ``fd`` (``stream``'s, flushed first) pointed at the null device for
    the block, then restored. It acts on the whole process."""
    stream.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(devnull)
        os.close(saved)


def stdout_muted() -> contextlib.AbstractContextManager[None]:
    """Point file descriptor 1 at the null device for a while: PyBullet writes its warnings
    (``b3Warning[...]``, when a body cannot be built) to standard output from C, where
    JSON lines go. Only for code that nothing else prints from meanwhile (it acts on the
    whole process)."""
    return _to_devnull(1, sys.stdout)


def load_pybullet() -> Any:
    """Import PyBullet (extra ``projection``) without its build banner.

    PyBullet prints ``pybullet build time: ...`` on standard error from C when it is first
    imported; standard error carries the command line's ``error:`` lines and progress bars,
    so file descriptor 2 is pointed at the null device for the import. Call it from the
    thread that writes the output (the projector and the simulation harness do, before
    anything else needs PyBullet).
    """
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    with _to_devnull(2, sys.stderr):
        return require("pybullet", "projection")
