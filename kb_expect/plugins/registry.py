"""The source registry: knowledge sources found through entry points, loaded lazily.

Every source, built-in or third-party, is registered in the entry-point group
``kb_expect.sources``::

    [project.entry-points."kb_expect.sources"]
    geometry = "kb_expect.sources.geometry:GeometrySource"

Listing the sources reads only the installed packages' metadata; a source's module is
imported when it is first asked for. A source that cannot load (missing extra, import
error, not a :class:`~kb_expect.plugins.source.KnowledgeSource`) is reported with its reason and a
warning, never a crash of the host.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from importlib.metadata import EntryPoint
from typing import Any

from kb_expect.errors import SourceError, UnknownSourceError
from kb_expect.plugins.entry import by_name
from kb_expect.plugins.source import KnowledgeSource

__all__ = ["ENTRY_POINT_GROUP", "SourceInfo", "SourceRegistry"]

ENTRY_POINT_GROUP = "kb_expect.sources"


@dataclass(frozen=True, slots=True)
class SourceInfo:
    """What the registry knows of one source.

    ``available`` is true when it loaded and has what it needs; otherwise ``reason`` says why
    not.
    """

    name: str
    target: str
    distribution: str | None
    available: bool
    reason: str | None
    description: str = ""
    reads: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready form."""
        return {"name": self.name, "available": self.available, "reason": self.reason,
                "target": self.target, "distribution": self.distribution,
                "description": self.description, "reads": self.reads}


class SourceRegistry:
    """The installed knowledge sources.

    Parameters
    ----------
    eps:
        The entry points to use; default: those installed in the group
        ``kb_expect.sources``. Sources can also be added with :meth:`register`.
    """

    def __init__(self, eps: Iterable[EntryPoint] | None = None) -> None:
        self._eps: dict[str, EntryPoint] = {
            ep.name: ep for ep in by_name(ENTRY_POINT_GROUP, "knowledge source", eps)}
        self._loaded: dict[str, type[KnowledgeSource]] = {}
        self._errors: dict[str, str] = {}

    def names(self) -> list[str]:
        """Every registered name, available or not, sorted."""
        return sorted(set(self._eps) | set(self._loaded))

    def register(self, cls: type[KnowledgeSource]) -> None:
        """Register a source class directly (for programs and notebooks)."""
        if not (isinstance(cls, type) and issubclass(cls, KnowledgeSource)):
            raise SourceError(f"{cls!r} is not a KnowledgeSource subclass")
        if not cls.name:
            raise SourceError(f"{cls.__qualname__} has no name: set its class attribute "
                              "'name'")
        self._loaded[cls.name] = cls
        self._errors.pop(cls.name, None)

    def _load(self, name: str) -> type[KnowledgeSource] | None:
        if name in self._loaded:
            return self._loaded[name]
        if name in self._errors:
            return None
        ep = self._eps.get(name)
        if ep is None:
            raise UnknownSourceError(f"unknown source {name!r}; installed: "
                                     f"{', '.join(self.names()) or 'none'}", field="source")
        try:
            obj = ep.load()
        except Exception as exc:  # a broken plugin must not take the host down
            self._errors[name] = f"cannot be imported: {type(exc).__name__}: {exc}"
            warnings.warn(f"knowledge source {name!r} {self._errors[name]}", stacklevel=3)
            return None
        if not (isinstance(obj, type) and issubclass(obj, KnowledgeSource)):
            self._errors[name] = f"{ep.value} is not a KnowledgeSource subclass"
        elif not obj.name:
            self._errors[name] = f"{ep.value} has no name (its class attribute 'name')"
        elif obj.name != name:
            self._errors[name] = (f"{ep.value} calls itself {obj.name!r}, "
                                  f"but is registered as {name!r}")
        else:
            self._loaded[name] = obj
            return obj
        warnings.warn(f"knowledge source {name!r}: {self._errors[name]}", stacklevel=3)
        return None

    def info(self, name: str) -> SourceInfo:
        """What is known of source ``name``, loading it if needed.

        Raises :class:`~kb_expect.errors.UnknownSourceError` for a name not registered.
        """
        cls = self._load(name)
        ep = self._eps.get(name)
        target = ep.value if ep is not None else f"{cls.__module__}:{cls.__qualname__}" \
            if cls else "?"
        dist = ep.dist.name if ep is not None and ep.dist is not None else None
        if cls is None:
            return SourceInfo(name, target, dist, False, self._errors[name])
        reason = cls.unavailable_reason()
        return SourceInfo(name, target, dist, reason is None, reason, cls.description,
                          cls.reads.to_dict())

    def all(self) -> list[SourceInfo]:
        """Every registered source, with whether it is available."""
        return [self.info(n) for n in self.names()]

    def available(self) -> list[str]:
        """The names of the sources that can run here, sorted."""
        return [i.name for i in self.all() if i.available]

    def get(self, name: str) -> type[KnowledgeSource]:
        """The class of an available source.

        Raises :class:`~kb_expect.errors.UnknownSourceError` for an unknown name and
        :class:`~kb_expect.errors.SourceError` for one that cannot run here.
        """
        info = self.info(name)
        if not info.available:
            raise SourceError(f"source {name!r} is not available: {info.reason}")
        return self._loaded[name]

    def create(self, name: str, **options: Any) -> KnowledgeSource:
        """An instance of source ``name``, built with ``options``."""
        return self.get(name)(**options)
