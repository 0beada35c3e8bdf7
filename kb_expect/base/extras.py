"""Optional dependencies: import one lazily, or fail with the extra that installs it.

The core needs only numpy, networkx and PyYAML. Everything heavier (python-fcl, PyBullet,
rdflib, matplotlib) is an *extra*, imported where it is first needed through
:func:`require`, whose error names the ``pip install 'kb-expect[<extra>]'`` that fixes it.
"""

from __future__ import annotations

import importlib

from kb_expect.errors import MissingExtraError

__all__ = ["require"]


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
