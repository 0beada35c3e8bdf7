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

OWL restrictions are not part of the hierarchy; :mod:`kb_expect.storage_rules` reads the
storage-place restrictions from :attr:`Ontology.graph`.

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

import difflib
import functools
import importlib.resources
import os
import re
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, cast

from .errors import InputError
from .files import read_bytes
from .source import require

if TYPE_CHECKING:  # only for annotations: importing this module must not import rdflib
    from rdflib import Graph

__all__ = [
    "DECLARED_NS",
    "DEFAULT_ONTOLOGY",
    "FORMATS",
    "HOUSEHOLD_NS",
    "KNOWROB_NS",
    "Ontology",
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
    """The installed ``household.ttl``, or the one in the source checkout."""
    try:
        resource = importlib.resources.files("kb_expect.ontology_files") / "household.ttl"
    except ModuleNotFoundError:
        resource = None
    if isinstance(resource, Path) and resource.is_file():
        return resource
    return Path(__file__).resolve().parents[1] / "ontology" / "household.ttl"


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

    Attributes
    ----------
    graph:
        The parsed rdflib graph (all files together). Shared, not copied: do not modify it.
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

    __slots__ = ("graph", "files", "_iri", "_direct", "_up", "_down", "_label", "_knowrob",
                 "_names")

    graph: Graph
    files: tuple[Path, ...]

    def __init__(
        self,
        graph: Graph,
        files: Sequence[Path],
        iri: Mapping[str, str],
        direct: Mapping[str, Iterable[str]],
        label: Mapping[str, str],
        knowrob: Mapping[str, str],
    ) -> None:
        """Use :meth:`load` or :meth:`with_classes`; this builds the closure of ``direct``.

        ``iri`` names every class; ``direct`` maps a class to its direct superclasses,
        each of which must be in ``iri``.
        """
        self.graph = graph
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
        graphs = [_parse(path, max_bytes) for path in files]

        iri: dict[str, str] = {}
        direct: dict[str, set[str]] = {}
        label: dict[str, str] = {}
        knowrob: dict[str, str] = {}
        for graph in graphs:
            _scan(graph, iri, direct, label, knowrob)

        if len(graphs) == 1:
            merged = graphs[0]
        else:
            merged = _rdflib().Graph()
            for graph in graphs:
                for prefix, namespace in graph.namespaces():
                    merged.bind(prefix, namespace, override=False)
                merged += graph
        return cls(merged, files, iri, direct, label, knowrob)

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
        return Ontology(self.graph, self.files, iri, direct, label, self._knowrob)

    # -- questions ----------------------------------------------------------------------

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


def _parse(path: Path, max_bytes: int) -> Graph:
    """Read and parse one file, turning every failure into an InputError naming it."""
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
    rdflib = _rdflib()
    graph = rdflib.Graph()
    try:
        # data= rather than the path: rdflib reads nothing but these bytes.
        graph.parse(data=data, format=fmt, publicID=path.resolve().as_uri())
    except Exception as exc:  # noqa: BLE001 - rdflib's parsers raise many unrelated types
        message, line = _describe(exc)
        raise InputError(f"cannot parse as {_FORMAT_NAMES[fmt]}: {message}",
                         file=str(path), line=line) from None
    return cast("Graph", graph)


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
