"""The household ontology: which classes there are, and which is a kind of which.

An :class:`Ontology` is loaded from Turtle, RDF/XML or N-Triples files with rdflib (the
optional extra ``ontology``; this module imports rdflib only when a file is loaded). The
parsed graph is kept, and the class hierarchy is indexed once into plain dicts and frozen
sets, so the questions the knowledge sources ask at every validation (``is_a("Milk",
"Perishable")``) are dictionary look-ups.

Classes are named by their *local name*: the part of the IRI after the last ``#`` (or
``/``), which is also how world files name entity types. Only the told hierarchy is used:
``rdfs:subClassOf`` and ``owl:equivalentClass`` between named classes. Restrictions and
other anonymous classes are ignored and no OWL reasoning is done.

Loading never touches the network: only the files given are read, ``owl:imports`` is
kept in the graph but never followed, and the RDF/XML parser does not resolve external
entities. Parsing is bounded: a file larger than ``max_bytes`` is refused unread, and an
RDF/XML document type declaration with nested or parameter entities (the "billion
laughs") is refused before the parser sees it.

OWL restrictions are not part of the hierarchy; :mod:`kb_expect.sources.storage.rules` reads the
storage-place restrictions from :attr:`Ontology.graph`.

The index cache
---------------
Importing rdflib and parsing the household ontology cost a fresh process 0.1 to 0.2 s
(about 0.09 s of CPU), which every ``kb-expect check`` or ``replay`` paid to read its
world. So the index of each file (its classes' IRIs, direct superclasses, labels and
KnowRob links) is kept on disk after the first parse, keyed by the SHA-256 of the file's
bytes together with everything else the index depends on: the cache format, this module's
own source (an edit to the indexing code is a new key), rdflib's version, the parser, and
the base IRI that relative IRIs resolve against (the file's location). A later process
that reads the same bytes finds the index under that key and does not import rdflib at
all; :attr:`Ontology.graph` is then parsed from those bytes only when something asks for
it (the storage rules do). A changed file is a new key, so a stale index is never used.

Where: ``$KB_EXPECT_CACHE`` if set, else ``$XDG_CACHE_HOME/kb-expect``, else
``~/.cache/kb-expect`` (:func:`cache_folder`); one file ``ontology-<key>.idx`` per ontology
file, at most 128 of them (a write beyond removes the least recently used), safe to
delete at any time. Each is two lines of JSON, never pickle: a header with the format, the
key and the length and SHA-256 of the second line, then the index. An entry that does not
check out (truncated, corrupted, another format or key, a superclass it does not list) is
ignored and written again. Entries are written to a temporary file and renamed into place,
so a reader sees a whole entry or none (and the checksum catches a file a crash left
torn). A folder that cannot be created or written, or an entry that cannot be read, only
means parsing as without the cache: never an error. The answers are the same either way.
An entry can change answers, never run code: a folder shared with others
(``KB_EXPECT_CACHE``) is trusted for the answers by whoever reads it.

Examples
--------
>>> onto = default_ontology()
>>> onto.is_a("Milk", "Perishable")
True
>>> onto.chain("Milk", "Perishable")
['Milk', 'DairyProduct', 'Perishable']
>>> onto.knowrob_class("Milk")
'http://knowrob.org/kb/knowrob.owl#CowsMilk-Product'
"""

from __future__ import annotations

import contextlib
import difflib
import functools
import hashlib
import importlib.resources
import json
import os
import re
import threading
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, NamedTuple, cast

from kb_expect.base.extras import require
from kb_expect.base.files import read_bytes
from kb_expect.errors import InputError

if TYPE_CHECKING:  # only for annotations: importing this module must not import rdflib
    from rdflib import Graph

__all__ = [
    "DECLARED_NS",
    "DEFAULT_ONTOLOGY",
    "FORMATS",
    "HOUSEHOLD_NS",
    "KNOWROB_NS",
    "Ontology",
    "cache_folder",
    "default_ontology",
    "local_name",
    "read_graph",
]

HOUSEHOLD_NS = "https://kb-expect.dev/ontology/household#"
"""Namespace of the household ontology (prefix ``kbx:``)."""

KNOWROB_NS = "http://knowrob.org/kb/knowrob.owl#"
"""Namespace of the KnowRob ontology."""

DECLARED_NS = "https://kb-expect.dev/ontology/declared#"
"""Namespace given to classes declared by a world (:meth:`Ontology.with_classes`)."""

FORMATS: Mapping[str, str] = {
    ".ttl": "turtle",
    ".owl": "xml",
    ".rdf": "xml",
    ".xml": "xml",
    ".nt": "nt",
}
"""rdflib parser name by file suffix."""

_FORMAT_NAMES = {"turtle": "Turtle", "xml": "RDF/XML", "nt": "N-Triples"}

# The vocabularies' own classes (owl:Thing, rdfs:Resource, ...) are not household classes.
_BUILTIN_NAMESPACES = (
    "http://www.w3.org/2002/07/owl#",
    "http://www.w3.org/2000/01/rdf-schema#",
    "http://www.w3.org/1999/02/22-rdf-syntax-ns#",
    "http://www.w3.org/2001/XMLSchema#",
)

_KNOWROB_LINKS = (  # annotation properties read as "the KnowRob class of this class"
    "http://www.w3.org/2004/02/skos/core#exactMatch",
    "http://www.w3.org/2004/02/skos/core#closeMatch",
    HOUSEHOLD_NS + "knowrobClass",
)


def _default_path() -> Path:
    """The ``household.ttl`` installed with the package (the data package
    ``kb_expect.ontology_files``, which is the checkout's ``ontology/`` folder in an editable
    install)."""
    return Path(str(importlib.resources.files("kb_expect.ontology_files") / "household.ttl"))


DEFAULT_ONTOLOGY: Path = _default_path()
"""The household ontology shipped with kb-expect."""


def local_name(iri: str) -> str:
    """The local name of an IRI: what follows the last ``#``, else the last ``/``.

    >>> local_name("http://knowrob.org/kb/knowrob.owl#CowsMilk-Product")
    'CowsMilk-Product'
    >>> local_name("https://example.org/classes/Toaster")
    'Toaster'
    """
    for sep in ("#", "/", ":"):
        if sep in iri:
            return iri.rsplit(sep, 1)[1]
    return iri


def _rdflib() -> ModuleType:
    return cast(ModuleType, require("rdflib", "ontology"))


class Ontology:
    """A class hierarchy loaded from ontology files, indexed for fast look-ups.

    Build one with :meth:`load` (or :func:`default_ontology`); :meth:`with_classes` gives
    a copy that also knows classes declared by a world. An ontology is immutable.

    Classes with the same local name in different namespaces are one class here: their
    superclasses are united, and :meth:`iri` and :meth:`label` come from the first file
    that names it. Look-ups that answer a yes/no question (:meth:`known`, :meth:`is_a`,
    :meth:`chain`, :meth:`knowrob_class`) accept unknown names; the others raise
    :class:`~kb_expect.errors.InputError` for them, suggesting close names.

    The rdflib graph of the files is :attr:`graph`, parsed on first use when the index
    came from the cache.

    Attributes
    ----------
    files:
        The files it was loaded from, in order.

    Examples
    --------
    >>> onto = default_ontology()
    >>> onto.is_a("Fork", "KitchenItem"), onto.is_a("Table", "KitchenItem")
    (True, False)
    >>> sorted(onto.subclasses("DairyProduct"))
    ['Butter', 'Cheese', 'DairyProduct', 'Milk', 'Yogurt']
    """

    __slots__ = ("_graph", "files", "_iri", "_direct", "_up", "_down", "_label", "_knowrob",
                 "_names")

    files: tuple[Path, ...]

    def __init__(
        self,
        graph: Graph | _LazyGraph,
        files: Sequence[Path],
        iri: Mapping[str, str],
        direct: Mapping[str, Iterable[str]],
        label: Mapping[str, str],
        knowrob: Mapping[str, str],
    ) -> None:
        """Use :meth:`load` or :meth:`with_classes`; this builds the closure of ``direct``.

        ``iri`` names every class; ``direct`` maps a class to its direct superclasses,
        each of which must be in ``iri``. ``graph`` is the files' graph, or the
        :class:`_LazyGraph` that parses it when first asked.
        """
        self._graph = graph if isinstance(graph, _LazyGraph) else _LazyGraph.of(graph)
        self.files = tuple(files)
        self._iri: dict[str, str] = dict(iri)
        self._direct: dict[str, frozenset[str]] = {
            name: frozenset(direct.get(name, ())) - {name} for name in self._iri}
        self._label: dict[str, str] = {name: label.get(name, name) for name in self._iri}
        self._knowrob: dict[str, str] = {n: k for n, k in knowrob.items() if n in self._iri}
        self._names: tuple[str, ...] = tuple(sorted(self._iri))
        self._up: dict[str, frozenset[str]] = {
            name: _reachable(name, self._direct) for name in self._names}
        down: dict[str, set[str]] = {name: set() for name in self._names}
        for name, ups in self._up.items():
            for sup in ups:
                down[sup].add(name)
        self._down: dict[str, frozenset[str]] = {n: frozenset(s) for n, s in down.items()}

    # -- building -----------------------------------------------------------------------

    @classmethod
    def load(
        cls,
        paths: Sequence[Path | str] | None = None,
        *,
        max_bytes: int = 50_000_000,
    ) -> Ontology:
        """Parse ontology files and index their class hierarchy.

        The format follows the suffix (:data:`FORMATS`): ``.ttl`` Turtle; ``.owl``,
        ``.rdf``, ``.xml`` RDF/XML; ``.nt`` N-Triples. Only the files given are read:
        ``owl:imports`` is never followed (rdflib does not fetch imports, and nothing here
        does), and external XML entities are not resolved, so loading needs no network.

        Each file's index comes from the cache when the same bytes were indexed before
        (see the module docstring): then rdflib is not imported, and :attr:`graph` is
        parsed from those bytes when first asked for. The size and DTD checks apply
        either way.

        Parameters
        ----------
        paths:
            The files, in order of precedence for :meth:`iri` and :meth:`label`.
            ``None`` loads :data:`DEFAULT_ONTOLOGY`.
        max_bytes:
            Largest file accepted, in bytes; a larger file is refused before it is parsed.

        Returns
        -------
        Ontology

        Raises
        ------
        InputError
            When a file is missing, unreadable, too large, of an unknown format or does not
            parse; ``file`` names it and, when the parser says, ``line`` the line.
        MissingExtraError
            When rdflib is not installed.

        Examples
        --------
        >>> onto = Ontology.load([DEFAULT_ONTOLOGY])
        >>> onto.known("Refrigerator"), onto.known("Toaster")
        (True, False)
        """
        if paths is None:
            paths = [DEFAULT_ONTOLOGY]
        elif isinstance(paths, (str, os.PathLike)):
            paths = [paths]
        if not paths:
            raise InputError("no ontology files given; expected at least one path")
        if max_bytes <= 0:
            raise InputError(f"max_bytes must be positive, got {max_bytes}")
        files = [Path(p) for p in paths]
        folder = cache_folder()
        parts: list[tuple[_Source, Graph | None]] = []
        indexes: list[_Index] = []
        for path in files:  # one file at a time: the first bad file is the one reported
            source = _read_source(path, max_bytes)
            key = _cache_key(source) if folder is not None else None
            index = _cache_read(folder, key) if folder is not None and key else None
            graph: Graph | None = None
            if index is None:
                graph = _parse_source(source)
                index = _index(graph)
                if folder is not None and key:
                    _cache_write(folder, key, index, source)
            parts.append((source, graph))
            indexes.append(index)
        iri, direct, label, knowrob = _merge(indexes)
        return cls(_LazyGraph(parts), files, iri, direct, label, knowrob)

    def with_classes(self, extra: Mapping[str, Sequence[str]]) -> Ontology:
        """A copy that also knows the classes a world declares, with their superclasses.

        A world may declare types the ontology lacks (``types: {Toaster: [Appliance,
        KitchenItem]}``). Superclasses may be known classes or other declared ones; the
        declared classes must not form a cycle. A class the ontology already has cannot be
        declared again: ``Cup: [Floor]`` would silently make every cup a floor for every
        source, so a change to a known class belongs in the ontology itself. New classes
        get an IRI in :data:`DECLARED_NS`; the graph is shared unchanged.

        Parameters
        ----------
        extra:
            Declared class name → its direct superclasses (possibly empty).

        Returns
        -------
        Ontology
            ``self`` when ``extra`` is empty, else a new ontology.

        Raises
        ------
        InputError
            When a name is not a non-empty string or is already a class of the ontology,
            superclasses are not a list of names, a superclass is neither known nor
            declared, or the declarations form a cycle (``field`` is ``types.<name>``).

        Examples
        --------
        >>> onto = default_ontology().with_classes({"Toaster": ["Appliance", "KitchenItem"]})
        >>> onto.is_a("Toaster", "PhysicalObject")
        True
        >>> default_ontology().known("Toaster")
        False
        """
        if not extra:
            return self
        declared: dict[str, tuple[str, ...]] = {}
        for name, supers in extra.items():
            if not isinstance(name, str) or not name.strip():
                raise InputError(f"a declared type name must be a non-empty string, "
                                 f"got {name!r}", field="types")
            field = f"types.{name}"
            if isinstance(supers, str) or not isinstance(supers, Sequence):
                raise InputError(f"expected a list of superclass names, got {supers!r}",
                                 field=field)
            for sup in supers:
                if not isinstance(sup, str):
                    raise InputError(f"a superclass name must be a string, got {sup!r}",
                                     field=field)
            if name in self._iri:
                raise InputError(f"{name!r} is already a class of the ontology (a subclass "
                                 f"of {', '.join(sorted(self._direct.get(name, ())))  or 'nothing'}"
                                 "); types declares new classes only", field=field)
            declared[name] = tuple(supers)
        for name, supers in declared.items():
            for sup in supers:
                if sup not in self._iri and sup not in declared:
                    raise InputError(f"unknown superclass {sup!r} of declared type "
                                     f"{name!r}{self._hint(sup)}", field=f"types.{name}")
        cycle = _declared_cycle(declared)
        if cycle:
            raise InputError("the declared types form a cycle: " + " ⊑ ".join(cycle),
                             field=f"types.{cycle[0]}")

        iri = dict(self._iri)
        direct: dict[str, set[str]] = {name: set(sups) for name, sups in self._direct.items()}
        label = dict(self._label)
        for name, supers in declared.items():
            iri.setdefault(name, DECLARED_NS + name)
            label.setdefault(name, name)
            direct.setdefault(name, set()).update(supers)
        return Ontology(self._graph, self.files, iri, direct, label, self._knowrob)

    # -- questions ----------------------------------------------------------------------

    @property
    def graph(self) -> Graph:
        """The rdflib graph of all the files together (what the storage rules read).

        Shared, not copied: do not modify it. When the index came from the cache, the
        first access imports rdflib and parses the bytes that were read at load; a copy
        from :meth:`with_classes` shares the same graph.

        >>> len(default_ontology().graph) > 100
        True
        """
        return self._graph.get()

    def known(self, name: str) -> bool:
        """Whether ``name`` is a class of this ontology.

        >>> default_ontology().known("Cup")
        True
        """
        return name in self._iri

    def superclasses(self, name: str) -> frozenset[str]:
        """All superclasses of ``name``, transitively, including ``name`` itself.

        >>> sorted(default_ontology().superclasses("Fork"))
        ['Cutlery', 'Fork', 'KitchenItem', 'PhysicalObject', 'Tableware']
        """
        return self._up[self._check(name)]

    def direct_superclasses(self, name: str) -> frozenset[str]:
        """The told superclasses of ``name`` (not transitive, without ``name``).

        >>> sorted(default_ontology().direct_superclasses("Milk"))
        ['DairyProduct', 'Drink']
        """
        return self._direct[self._check(name)]

    def subclasses(self, cls: str) -> frozenset[str]:
        """All subclasses of ``cls``, transitively, including ``cls`` itself.

        >>> sorted(default_ontology().subclasses("Cutlery"))
        ['Cutlery', 'Fork', 'Knife', 'Spoon']
        """
        return self._down[self._check(cls)]

    def is_a(self, name: str, cls: str) -> bool:
        """Whether ``name`` ⊑ ``cls`` (reflexive); ``False`` when either is unknown.

        >>> onto = default_ontology()
        >>> onto.is_a("Kitchen", "Room"), onto.is_a("Room", "Room"), onto.is_a("Nosuch", "Room")
        (True, True, False)
        """
        ups = self._up.get(name)
        return ups is not None and cls in ups

    def chain(self, name: str, cls: str) -> list[str] | None:
        """A shortest path of direct subclass steps from ``name`` up to ``cls``.

        Ties go to the alphabetically first superclass. ``None`` when ``name`` is not a
        ``cls`` (or either is unknown); ``[name]`` when they are equal.

        >>> default_ontology().chain("Fork", "KitchenItem")
        ['Fork', 'Cutlery', 'Tableware', 'KitchenItem']
        >>> default_ontology().chain("Table", "KitchenItem") is None
        True
        """
        if not self.is_a(name, cls):
            return None
        parent: dict[str, str | None] = {name: None}
        queue = deque([name])
        while queue:
            here = queue.popleft()
            if here == cls:
                path: list[str] = []
                step: str | None = here
                while step is not None:
                    path.append(step)
                    step = parent[step]
                return path[::-1]
            for sup in sorted(self._direct[here]):
                if sup not in parent and cls in self._up[sup]:
                    parent[sup] = here
                    queue.append(sup)
        return None  # pragma: no cover - is_a guarantees a path

    def label(self, name: str) -> str:
        """The ``rdfs:label`` of ``name`` (English preferred), or ``name`` without one.

        >>> default_ontology().label("HazelnutSpread")
        'hazelnut spread'
        """
        return self._label[self._check(name)]

    def iri(self, name: str) -> str:
        """The full IRI of ``name``.

        >>> default_ontology().iri("Cup")
        'https://kb-expect.dev/ontology/household#Cup'
        """
        return self._iri[self._check(name)]

    def classes(self) -> list[str]:
        """Every class name, sorted.

        >>> "Milk" in default_ontology().classes()
        True
        """
        return list(self._names)

    def knowrob_class(self, name: str) -> str | None:
        """The IRI of the KnowRob class ``name`` corresponds to, or ``None``.

        Read from ``skos:exactMatch``, ``skos:closeMatch`` or ``kbx:knowrobClass``; a class
        that is itself in :data:`KNOWROB_NS` is its own KnowRob class.

        >>> default_ontology().knowrob_class("Table")
        'http://knowrob.org/kb/knowrob.owl#Table-PieceOfFurniture'
        >>> default_ontology().knowrob_class("Jam") is None
        True
        """
        return self._knowrob.get(name)

    def __contains__(self, name: object) -> bool:
        return name in self._iri

    def __len__(self) -> int:
        return len(self._names)

    def __repr__(self) -> str:
        names = ", ".join(path.name for path in self.files) or "declared classes"
        return f"Ontology({len(self._names)} classes from {names})"

    # -- helpers ------------------------------------------------------------------------

    def _check(self, name: str) -> str:
        if name not in self._iri:
            raise InputError(f"unknown ontology class {name!r}{self._hint(name)}")
        return name

    def _hint(self, name: str) -> str:
        close = difflib.get_close_matches(name, self._names, n=3) if isinstance(name, str) \
            else []
        return f"; did you mean {', '.join(map(repr, close))}?" if close else ""


def read_graph(path: Path | str, *, max_bytes: int = 50_000_000) -> Graph:
    """Parse one RDF file into an rdflib graph, with the same bounds and checks as
    :meth:`Ontology.load` (size limit, the DTD check, no network, :class:`InputError`
    naming the file), for readers of other RDF content such as semantic maps."""
    return _parse(Path(path), max_bytes)


@functools.lru_cache(maxsize=1)
def default_ontology() -> Ontology:
    """The household ontology (:data:`DEFAULT_ONTOLOGY`), loaded once and shared.

    >>> default_ontology() is default_ontology()
    True
    """
    return Ontology.load([DEFAULT_ONTOLOGY])


# ---------------------------------------------------------------------------------------
# parsing and indexing
# ---------------------------------------------------------------------------------------


class _Source(NamedTuple):
    """One ontology file as read: everything its parse depends on."""

    path: Path
    fmt: str
    """rdflib's parser name (:data:`FORMATS`)."""
    data: bytes
    base: str
    """The base IRI relative IRIs resolve against: the file's own ``file:`` URI."""


def _read_source(path: Path, max_bytes: int) -> _Source:
    """Read one file and check it before any parser sees it (suffix, size, DTD)."""
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise InputError(f"unknown ontology format {path.suffix or '(no suffix)'!r}; "
                         f"expected one of {', '.join(FORMATS)}", file=str(path))
    try:
        data = read_bytes(path, limit=max_bytes, field="", what="ontology file", quote=False)
    except InputError as exc:
        raise exc.located(file=str(path)) from None
    if fmt == "xml":
        _check_dtd(data, path)
    return _Source(path, fmt, data, path.resolve().as_uri())


def _parse_source(source: _Source) -> Graph:
    """Parse one file's bytes, turning every failure into an InputError naming it."""
    rdflib = _rdflib()
    graph = rdflib.Graph()
    try:
        # data= rather than the path: rdflib reads nothing but these bytes.
        graph.parse(data=source.data, format=source.fmt, publicID=source.base)
    except Exception as exc:  # noqa: BLE001 - rdflib's parsers raise many unrelated types
        message, line = _describe(exc)
        raise InputError(f"cannot parse as {_FORMAT_NAMES[source.fmt]}: {message}",
                         file=str(source.path), line=line) from None
    return cast("Graph", graph)


def _parse(path: Path, max_bytes: int) -> Graph:
    """Read and parse one file, turning every failure into an InputError naming it."""
    return _parse_source(_read_source(path, max_bytes))


class _LazyGraph:
    """The merged rdflib graph of an ontology's files, parsed when first asked for.

    Holds, per file, its parsed graph or (when the index came from the cache) the bytes
    read at load, so the graph is of the very bytes the index describes even if the file
    has changed since. Thread-safe; a failed parse is retried at the next request. Copies
    and pickles (an :class:`Ontology` can be sent to another process) get a lock of their
    own.
    """

    __slots__ = ("_parts", "_graph", "_lock")

    def __init__(self, parts: Sequence[tuple[_Source, Graph | None]]) -> None:
        self._parts: list[tuple[_Source, Graph | None]] = list(parts)
        self._graph: Graph | None = None
        self._lock = threading.Lock()
        if all(graph is not None for _, graph in self._parts):
            self._merge([cast("Graph", graph) for _, graph in self._parts])

    @classmethod
    def of(cls, graph: Graph) -> _LazyGraph:
        """A holder of a graph already parsed."""
        lazy = cls([])
        lazy._graph = graph
        return lazy

    def __getstate__(self) -> tuple[list[tuple[_Source, Graph | None]], Graph | None]:
        with self._lock:
            return self._parts, self._graph

    def __setstate__(self, state: tuple[list[tuple[_Source, Graph | None]], Graph | None],
                     ) -> None:
        self._parts, self._graph = state
        self._lock = threading.Lock()

    @property
    def parsed(self) -> bool:
        """Whether the graph exists yet (then :meth:`get` parses nothing)."""
        return self._graph is not None

    def get(self) -> Graph:
        """The graph, parsing the files whose graph is not there yet."""
        with self._lock:
            if self._graph is None:
                self._merge([graph if graph is not None else _parse_source(source)
                             for source, graph in self._parts])
            return cast("Graph", self._graph)

    def _merge(self, graphs: list[Graph]) -> None:
        if len(graphs) == 1:
            merged = graphs[0]
        else:
            merged = _rdflib().Graph()
            for graph in graphs:
                for prefix, namespace in graph.namespaces():
                    merged.bind(prefix, namespace, override=False)
                merged += graph
        self._graph = merged
        self._parts = []  # the bytes are not needed any more


_DTD_START = re.compile(rb"<!DOCTYPE\s+[^\s\[>]+[^\[>]*\[")
_PROLOG = re.compile(rb"(?:\xef\xbb\xbf)?(?:\s+|<\?.*?\?>|<!--.*?-->)*", re.DOTALL)
_DTD_PARTS = re.compile(
    rb"\s+"                                               # blanks
    rb"|<!--.*?-->"                                        # a comment
    rb"|<\?.*?\?>"                                         # a processing instruction
    rb"|<!ENTITY\s+(?P<pe>%\s+)?(?P<name>[^\s%&<>\"']+)\s+"
    rb"(?:(?P<value>\"[^\"]*\"|'[^']*')|(?P<external>SYSTEM|PUBLIC)\s[^>]*)\s*>"
    rb"|<!(?:ELEMENT|ATTLIST|NOTATION)\s(?:[^>\"']|\"[^\"]*\"|'[^']*')*>"
    rb"|(?P<end>\]\s*>)", re.DOTALL)
_MAX_ENTITIES = 10_000
_MAX_ENTITY_VALUE = 2048


def _check_dtd(data: bytes, path: Path) -> None:
    """Refuse a document type declaration that could make the XML parser do unbounded work.

    RDF/XML written by OWL tools declares its namespaces as internal entities
    (``<!ENTITY knowrob "http://knowrob.org/kb/knowrob.owl#">``); those are fine. Refused,
    before parsing: an entity whose value refers to another entity (the nesting behind
    "billion laughs", which expat stops only after rdflib has spent minutes on it),
    parameter entities, an entity value longer than 2,048 bytes (a long entity used many
    times), more than 10,000 entities, and a DTD this check cannot read.
    External entities (``SYSTEM``) are allowed but never resolved: the parser leaves them
    empty.
    """
    prolog = _PROLOG.match(data)  # the XML declaration, comments, blanks: however long
    start = _DTD_START.match(data, prolog.end() if prolog else 0)
    if start is None:
        return
    at, count = start.end(), 0
    while True:
        part = _DTD_PARTS.match(data, at)
        if part is None:
            line = data.count(b"\n", 0, at) + 1
            raise InputError("cannot check the XML document type declaration here; "
                             "only entity, element, attribute and notation declarations "
                             "are accepted", file=str(path), line=line)
        if part.group("end"):
            return
        if part.group("name"):
            name = part.group("name").decode("utf-8", "replace")
            count += 1
            value = part.group("value")
            refused = None
            if part.group("pe"):
                refused = f"parameter entity {name!r} in the DTD is refused"
            elif value is not None and (b"&" in value or b"%" in value):
                refused = (f"entity {name!r} refers to other entities (nested entities are "
                           f"refused: they can expand without bound)")
            elif value is not None and len(value) > _MAX_ENTITY_VALUE + 2:
                refused = (f"entity {name!r} is {len(value) - 2} bytes long, more than "
                           f"{_MAX_ENTITY_VALUE} (long entities used many times expand "
                           f"without bound)")
            elif count > _MAX_ENTITIES:
                refused = f"more than {_MAX_ENTITIES} entities in the DTD"
            if refused is not None:  # the line is counted only for the error
                raise InputError(refused, file=str(path),
                                 line=data.count(b"\n", 0, part.start()) + 1)
        at = part.end()


def _describe(exc: Exception) -> tuple[str, int | None]:
    """rdflib's message on one line, without the location it repeats, and the line."""
    line: int | None = None
    get_line = getattr(exc, "getLineNumber", None)  # xml.sax.SAXParseException
    if callable(get_line):
        line = get_line()
        message = f"{exc.getMessage()} (column {exc.getColumnNumber()})"  # type: ignore[attr-defined]
    else:
        lines = getattr(exc, "lines", None)  # rdflib's notation3.BadSyntax, 0-based
        if isinstance(lines, int):
            line = lines + 1
        why = getattr(exc, "_why", None)  # BadSyntax's reason, without its bytes dump
        if isinstance(why, str):
            message = f"Bad syntax ({why}){_near(exc)}"
        else:
            message = " ".join(str(exc).split())
            message = re.sub(r"^at line \d+ of <[^>]*>:\s*", "", message)
    if isinstance(exc, UnicodeDecodeError):
        message = f"not UTF-8 text ({message})"
    return message or type(exc).__name__, line


def _near(exc: Exception) -> str:
    """`` at '<text>'``: where a BadSyntax points, up to the end of that line."""
    text, at = getattr(exc, "_str", None), getattr(exc, "_i", None)
    if not isinstance(text, bytes) or not isinstance(at, int):
        return ""
    rest = text[at:at + 60].decode("utf-8", "replace").strip()
    rest = rest.splitlines()[0] if rest else ""
    return f" at {rest!r}" if rest else " at the end of the file"


class _Index(NamedTuple):
    """What :class:`Ontology` needs of one file: its named classes by local name, their
    direct superclasses (each also a class of the file), labels and KnowRob links."""

    iri: dict[str, str]
    direct: dict[str, set[str]]
    label: dict[str, str]
    knowrob: dict[str, str]


def _index(graph: Any) -> _Index:
    """One file's graph indexed (:func:`_scan` into empty dicts)."""
    index = _Index({}, {}, {}, {})
    _scan(graph, *index)
    return index


def _merge(
    indexes: Iterable[_Index],
) -> tuple[dict[str, str], dict[str, set[str]], dict[str, str], dict[str, str]]:
    """The files' indexes as one, earlier files first.

    The same as scanning the files' graphs in turn into one index: IRIs, labels and
    KnowRob links come from the first file that has one for the name, superclasses are
    united. So a file's index can be cached on its own, whatever files it is loaded with.
    """
    iri: dict[str, str] = {}
    direct: dict[str, set[str]] = {}
    label: dict[str, str] = {}
    knowrob: dict[str, str] = {}
    for index in indexes:
        for name, full in index.iri.items():
            iri.setdefault(name, full)
            direct.setdefault(name, set()).update(index.direct.get(name, ()))
        for name, text in index.label.items():
            label.setdefault(name, text)
        for name, link in index.knowrob.items():
            knowrob.setdefault(name, link)
    return iri, direct, label, knowrob


def _scan(
    graph: Any,
    iri: dict[str, str],
    direct: dict[str, set[str]],
    label: dict[str, str],
    knowrob: dict[str, str],
) -> None:
    """Add one graph's named classes and told subclass edges to the index being built."""
    rdflib = _rdflib()
    rdf, rdfs, owl = rdflib.RDF, rdflib.RDFS, rdflib.OWL
    uriref = rdflib.URIRef

    def named(node: object) -> str | None:
        if not isinstance(node, uriref) or str(node).startswith(_BUILTIN_NAMESPACES):
            return None
        return local_name(str(node)) or None

    nodes: set[Any] = set()
    for kind in (owl.Class, rdfs.Class):
        nodes.update(s for s in graph.subjects(rdf.type, kind) if named(s))
    edges: list[tuple[str, str]] = []
    for s, o in graph.subject_objects(rdfs.subClassOf):
        sub, sup = named(s), named(o)
        if sub and sup:
            nodes.update((s, o))
            edges.append((sub, sup))
    for s, o in graph.subject_objects(owl.equivalentClass):
        one, other = named(s), named(o)
        if one and other:
            nodes.update((s, o))
            edges += [(one, other), (other, one)]

    for node in sorted(nodes, key=str):
        name = cast(str, named(node))
        iri.setdefault(name, str(node))
        direct.setdefault(name, set())
        if name not in label:
            text = _pick_label(graph.objects(node, rdfs.label))
            if text:
                label[name] = text
        if name not in knowrob:
            if str(node).startswith(KNOWROB_NS):
                knowrob[name] = str(node)
            else:
                for link in _KNOWROB_LINKS:
                    targets = sorted(str(t) for t in graph.objects(node, uriref(link))
                                     if isinstance(t, uriref) and str(t).startswith(KNOWROB_NS))
                    if targets:
                        knowrob[name] = targets[0]
                        break
    for sub, sup in edges:
        if sub != sup:
            direct[sub].add(sup)


def _pick_label(literals: Iterable[Any]) -> str | None:
    """English first, then no language tag, then any; ties broken alphabetically."""
    def rank(lit: Any) -> int:
        language = getattr(lit, "language", None)
        if language is None:
            return 1
        return 0 if language.lower().split("-")[0] == "en" else 2

    ranked = sorted((rank(lit), str(lit)) for lit in literals)
    return ranked[0][1] if ranked else None


def _reachable(start: str, direct: Mapping[str, frozenset[str]]) -> frozenset[str]:
    """``start`` and every class above it; safe on cycles."""
    seen = {start}
    stack = [start]
    while stack:
        for sup in direct.get(stack.pop(), ()):
            if sup not in seen:
                seen.add(sup)
                stack.append(sup)
    return frozenset(seen)


def _declared_cycle(declared: Mapping[str, Sequence[str]]) -> list[str] | None:
    """A cycle of declared subclass steps (``['A', 'B', 'A']``), or ``None``.

    Only declared classes can be on a cycle: known classes never have declared
    superclasses. Iterative depth-first search, so a long chain cannot overflow the stack.

    >>> _declared_cycle({"A": ["B"], "B": ["A"]}), _declared_cycle({"A": ["B"], "B": []})
    (['A', 'B', 'A'], None)
    """
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    for start in sorted(declared):
        if state.get(start):
            continue
        path = [start]
        state[start] = 1
        stack = [iter(declared[start])]
        while stack:
            sup = next(stack[-1], None)
            if sup is None:
                state[path.pop()] = 2
                stack.pop()
            elif sup in declared:
                if state.get(sup) == 1:
                    return path[path.index(sup):] + [sup]
                if not state.get(sup):
                    state[sup] = 1
                    path.append(sup)
                    stack.append(iter(declared[sup]))
    return None


# ---------------------------------------------------------------------------------------
# the index cache
# ---------------------------------------------------------------------------------------

_CACHE_FORMAT = "kb-expect/ontology-index@1"
"""The entries' format; a change to what an entry holds or means is a new version."""

_CACHE_ENTRY_LIMIT = 1 << 28
"""Largest entry read, in bytes (an index is far smaller than the largest ontology file)."""

_CACHE_MAX_ENTRIES = 128
"""Entries kept: a write beyond this many removes the least recently used. Every file ever
loaded has an entry, temporary ones too (a test or a benchmark may write hundreds), so the
cache is bounded; the household ontology's entry is 10 KB, KnowRob's 125 KB."""

_CACHE_TEMP_AGE_S = 3600.0
"""Seconds (an hour) after which a temporary file of the cache is taken for one left over
from a process that died while writing it, and removed. Housekeeping of the cache, not a
threshold on data: no result depends on it."""


def cache_folder() -> Path | None:
    """The folder of the ontology index cache, or ``None`` when there is none.

    ``$KB_EXPECT_CACHE`` if set and not empty, else ``$XDG_CACHE_HOME/kb-expect`` (when
    that is an absolute path, as the XDG specification asks), else ``~/.cache/kb-expect``;
    ``None`` when the home folder is unknown. The folder need not exist: it is created
    when an entry is first written, and nothing fails when it cannot be. Read at every
    :meth:`Ontology.load`, so a change of the variables takes effect at the next load.
    """
    own = os.environ.get("KB_EXPECT_CACHE")
    if own:
        return Path(own)
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "kb-expect"
    try:
        return Path.home() / ".cache" / "kb-expect"
    except (RuntimeError, KeyError, OSError):  # no HOME and no password entry
        return None


@functools.cache
def _code_fingerprint() -> str:
    """The SHA-256 of this module's source: an edit to the indexing code is a new key.

    Without a readable source (a zip or bytecode-only install) the package version
    stands in, which changes with every release.
    """
    try:
        return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
    except OSError:
        from kb_expect._version import __version__

        return f"kb-expect {__version__}"


def _cache_key(source: _Source) -> str | None:
    """The cache key of one file: SHA-256 over what its index depends on and its bytes.

    ``None`` when rdflib is not installed: then there is nothing to key on, and the load
    fails as without the cache (:class:`~kb_expect.errors.MissingExtraError`).
    """
    import importlib.metadata  # already imported by the registry in a command

    try:
        rdflib_version = importlib.metadata.version("rdflib")
    except importlib.metadata.PackageNotFoundError:
        return None
    digest = hashlib.sha256()
    head = "\n".join([_CACHE_FORMAT, _code_fingerprint(), f"rdflib {rdflib_version}",
                      source.fmt, source.base, ""])
    digest.update(head.encode("utf-8", "surrogateescape"))
    digest.update(source.data)
    return digest.hexdigest()


def _entry_path(folder: Path, key: str) -> Path:
    return folder / f"ontology-{key}.idx"


def _cache_read(folder: Path, key: str) -> _Index | None:
    """The cached index under ``key``, or ``None`` when there is none that checks out.

    The header must name this format and this key, and the body must have the length and
    SHA-256 the header gives and the shape :func:`_index_from_rows` accepts. Anything else
    (a missing, unreadable, truncated, corrupted or foreign file) is a miss.
    """
    try:
        raw = read_bytes(_entry_path(folder, key), limit=_CACHE_ENTRY_LIMIT, field="",
                         what="cache entry", quote=False)
        head, newline, body = raw.partition(b"\n")
        header = json.loads(head) if newline else None
        if not isinstance(header, dict) or header.get("format") != _CACHE_FORMAT \
                or header.get("key") != key or header.get("bytes") != len(body) \
                or header.get("sha256") != hashlib.sha256(body).hexdigest():
            return None
        index = _index_from_rows(json.loads(body))
    except (InputError, ValueError, RecursionError):  # JSON or UTF-8 errors are ValueErrors
        return None
    if index is not None:
        with contextlib.suppress(OSError):  # recently used: the last to be pruned
            os.utime(_entry_path(folder, key))
    return index


def _cache_write(folder: Path, key: str, index: _Index, source: _Source) -> None:
    """Store ``index`` under ``key``: a temporary file renamed into place, so that readers
    see a whole entry or none. Any failure leaves the cache as it was, silently."""
    rows = [[name, index.iri[name], sorted(index.direct.get(name, ())),
             index.label.get(name), index.knowrob.get(name)] for name in sorted(index.iri)]
    body = json.dumps({"classes": rows}, separators=(",", ":")).encode("ascii") + b"\n"
    header = json.dumps({"format": _CACHE_FORMAT, "key": key, "bytes": len(body),
                         "sha256": hashlib.sha256(body).hexdigest(),
                         "file": str(source.path)}).encode("ascii") + b"\n"
    try:
        import tempfile

        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd, temp = tempfile.mkstemp(prefix=".ontology-", suffix=".tmp", dir=folder)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(header + body)
            os.replace(temp, _entry_path(folder, key))
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(temp)
            raise
    except (OSError, ValueError):  # read-only, full, not a folder, a NUL in the path, ...
        return
    _cache_prune(folder)


def _cache_prune(folder: Path) -> None:
    """Remove the least recently used entries beyond :data:`_CACHE_MAX_ENTRIES`, and
    temporary files left over (older than :data:`_CACHE_TEMP_AGE_S`). Other files are
    left alone; a file another process removed first is no matter."""
    import time

    entries: list[tuple[int, str]] = []
    try:
        with os.scandir(folder) as scan:
            for item in scan:
                name = item.name
                if not (name.startswith("ontology-") and name.endswith(".idx")
                        or name.startswith(".ontology-") and name.endswith(".tmp")):
                    continue
                with contextlib.suppress(OSError):
                    mtime = item.stat(follow_symlinks=False).st_mtime_ns
                    if name.endswith(".tmp"):
                        if time.time_ns() - mtime > _CACHE_TEMP_AGE_S * 1e9:
                            os.unlink(item.path)
                    else:
                        entries.append((mtime, item.path))
    except OSError:
        return
    entries.sort()
    for _, path in entries[:max(0, len(entries) - _CACHE_MAX_ENTRIES)]:
        with contextlib.suppress(OSError):
            os.unlink(path)


def _index_from_rows(doc: object) -> _Index | None:
    """An index from an entry's body ``{"classes": [[name, iri, [superclass, ...], label,
    knowrob], ...]}``, or ``None`` when it is not exactly that shape.

    >>> _index_from_rows({"classes": [["A", "urn:x#A", ["B"], None, None],
    ...                               ["B", "urn:x#B", [], "b", None]]}).direct
    {'A': {'B'}, 'B': set()}
    >>> _index_from_rows({"classes": [["A", "urn:x#A", ["Nosuch"], None, None]]}) is None
    True
    """
    if not isinstance(doc, dict) or set(doc) != {"classes"} or \
            not isinstance(doc["classes"], list):
        return None
    index = _Index({}, {}, {}, {})
    for row in doc["classes"]:
        if not isinstance(row, list) or len(row) != 5:
            return None
        name, full, supers, text, link = row
        if not isinstance(name, str) or not name or name in index.iri \
                or not isinstance(full, str) or not isinstance(supers, list) \
                or not all(isinstance(sup, str) for sup in supers) \
                or not isinstance(text, (str, type(None))) \
                or not isinstance(link, (str, type(None))):
            return None
        index.iri[name] = full
        index.direct[name] = set(supers)
        if text is not None:
            index.label[name] = text
        if link is not None:
            index.knowrob[name] = link
    if any(sup not in index.iri for supers in index.direct.values() for sup in supers):
        return None
    return index
