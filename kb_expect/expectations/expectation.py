"""The expectation interface: the framework owns validation, a type implements one method.

An *expectation* is explicit knowledge of how the world normally is. Validating it gives a
*normality* in [0, 1] (1 fully met, 0 not at all) or *unknown*. A new expectation type
subclasses :class:`Expectation` and implements :meth:`Expectation.measure`; the framework's
:meth:`Expectation.validate` checks readiness, catches failures, rejects nonsense and stamps
the result with the time and the source.

Expectations read the scene at validation time and never keep a copy of it.

Examples
--------
>>> class Dry(Expectation):
...     type = "logical"
...     def measure(self, scene, t):
...         return Measurement(0.0 if scene["wet"] else 1.0, f"wet={scene['wet']}")
>>> Dry("demo:dry(floor)", "the floor is dry").validate({"wet": True}, t=1.0).normality
0.0
"""

from __future__ import annotations

import math
import re
from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from typing import Any, ClassVar, NamedTuple

from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.errors import InputError
from kb_expect.expectations.hooks import Always, Hook, check_hooks
from kb_expect.expectations.status import Evidence, Status, Validation

__all__ = ["Expectation", "Measurement", "Unknown", "SceneView"]

SceneView = Any
"""Whatever the expectations read: the scene graph's read-only view, or any object a user's
expectation understands. The framework never looks inside it."""

_ID_RE = re.compile(r"^[A-Za-z_][\w.\-]*:\S+$")
_VALID = Status.VALID
_tuple_new = tuple.__new__
_ALWAYS: tuple[Hook, ...] = (Always(),)


class Measurement(NamedTuple):
    """What :meth:`Expectation.measure` returns when it could judge: a normality and why
    (a string, or an :class:`~kb_expect.expectations.status.Evidence` formatted only when read)."""

    normality: float
    evidence: str | Evidence


class Unknown(NamedTuple):
    """What :meth:`Expectation.measure` returns when it cannot judge, and why.

    ``status`` is :attr:`Status.UNREADY` (not yet), :attr:`Status.STALE` (inputs too old) or
    :attr:`Status.FAILED`.
    """

    reason: str
    status: Status = Status.UNREADY


class Expectation(ABC):
    """Base class of every expectation.

    Parameters
    ----------
    id:
        Stable, unique id that begins with the source's name and a colon
        (``naive_physics:supported(cup_1)``).
    statement:
        The expectation in words (``cup_1 is supported``).
    source:
        Registered name of the knowledge source that raised it. Defaults to the id's prefix;
        when given it must equal that prefix.
    subjects:
        Ids of the entities, regions or agents it is about.
    name:
        Short name of its node in the tree; defaults to the id without the source prefix.
    reads:
        Keys of what it reads (``entity:cup_1``, ``context:phase``), for :class:`OnChange`.
    hooks:
        When it is validated: built-in hooks, or hooks of your own with a ``due()`` method
        (see :mod:`kb_expect.expectations.hooks`); default: at every validation.
    critical:
        If set, a threshold: when the normality falls below it the expectation is an alarm and
        sets every category above it, up to the root, to at most its value.
    """

    type: ClassVar[str] = "expectation"
    """The type name shown in JSON (``logical``, ``temporal``, ``probabilistic``, ...)."""

    content: object = None
    """What the expectation stands for beyond its statement, subjects, reads and threshold,
    as a value compared with ``==``; ``None`` by default. When a source regenerates an
    expectation with an id already in the pool, the monitor adapts the pool to the new one
    only if something it compares changed (:func:`kb_expect.runtime.monitor.signature`),
    and this is the part a type chooses: one whose meaning lies in numbers the statement
    does not show (an online source's distribution, an expected duration) sets it to a
    tuple of them, so a changed number reaches the pool. A subclass sets it in
    ``__init__`` (with ``"content"`` in its ``__slots__``) or overrides it with a
    property."""

    __slots__ = ("id", "statement", "source", "subjects", "name", "reads", "hooks", "critical")

    def __init__(
        self,
        id: str,
        statement: str,
        *,
        source: str | None = None,
        subjects: Iterable[str] = (),
        name: str | None = None,
        reads: Iterable[str] = (),
        hooks: Sequence[Hook] = _ALWAYS,
        critical: float | None = None,
    ) -> None:
        if not isinstance(id, str) or not _ID_RE.match(id):
            raise InputError(f"must look like '<source>:<name>', got {id!r}", field="id")
        prefix = id.split(":", 1)[0]
        if source is None:
            source = prefix
        elif source != prefix:
            raise InputError(f"id {id!r} must begin with its source {source!r} and a colon",
                             field="id")
        if critical is not None and not (isinstance(critical, (int, float))
                                         and not isinstance(critical, bool)
                                         and 0.0 < float(critical) <= 1.0):
            raise InputError(f"must be a threshold in (0, 1], got {critical!r}", field="critical")
        if not statement or not isinstance(statement, str):
            raise InputError(f"must be a non-empty string, got {statement!r}", field="statement")
        self.id = id
        self.statement = statement
        self.source = source
        self.subjects: tuple[str, ...] = tuple(subjects)
        self.name = name if name is not None else id.split(":", 1)[1]
        self.reads: frozenset[str] = frozenset(reads)
        self.hooks: tuple[Hook, ...] = _ALWAYS if hooks is _ALWAYS else check_hooks(hooks)
        self.critical = None if critical is None else float(critical)

    _checks_ready: ClassVar[bool] = False
    """Whether the type overrides :meth:`is_ready` (set per subclass: the hot path of
    :meth:`validate` skips the call for the many that do not)."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._checks_ready = cls.is_ready is not Expectation.is_ready

    # -- the one method a type implements ----------------------------------------------------
    @abstractmethod
    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        """Measure how normal the situation is for this expectation at time ``t``.

        Return a :class:`Measurement` (normality in [0, 1] and evidence), or :class:`Unknown`
        when it cannot judge. It may raise: the framework reports that as a failure.
        """

    def is_ready(self, scene: SceneView, t: float) -> bool:
        """True when the expectation can be validated now. Default: always."""
        return True

    @property
    def confidence(self) -> float:
        """How certain this prediction is, in [0, 1]; 1 by default.

        A measure of the expectation itself, not of the situation: a logical rule is
        certain (1), while a prediction from a spread-out distribution is less so (a
        probabilistic type overrides this). A combiner may weigh its children by it; the
        normality does not include it.
        """
        return 1.0

    def revalidate_at(self, scene: SceneView, t: float) -> float | None:
        """A later time at which the result may change by itself (a fact going stale), so
        the pool validates again then whatever its hooks say; ``None`` (default): never."""
        return None

    # -- owned by the framework --------------------------------------------------------------
    def validate(self, scene: SceneView, t: float) -> Validation:
        """Validate at time ``t``: never raises, never returns a normality outside [0, 1]."""
        try:
            if self._checks_ready and not self.is_ready(scene, t):
                return Validation(None, Status.UNREADY, "not ready yet", t, self.source)
            result = self.measure(scene, t)
        except Exception as exc:  # a failing expectation must not take the monitor down
            return Validation(None, Status.FAILED, f"{type(exc).__name__}: {exc}", t, self.source)
        if type(result) is Measurement:  # the fast path: a plain float in [0, 1]
            value = result.normality
            if type(value) is float and 0.0 <= value <= 1.0:
                # Validation(value, Status.VALID, ...) without the NamedTuple's __new__
                return _tuple_new(Validation, (value, _VALID, result.evidence, t, self.source))
        if isinstance(result, Unknown):
            status = result.status if result.status is not Status.VALID else Status.FAILED
            return Validation(None, status, result.reason, t, self.source)
        if not isinstance(result, Measurement):
            return Validation(None, Status.FAILED,
                              f"measure() returned {type(result).__name__}, not a Measurement",
                              t, self.source)
        value = result.normality
        eps = DEFAULT_TOLERANCES.normality_eps
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or not -eps <= value <= 1.0 + eps):
            return Validation(None, Status.FAILED,
                              f"measured normality {value!r} is not a number in [0, 1]",
                              t, self.source)
        return Validation(min(1.0, max(0.0, float(value))), Status.VALID, result.evidence, t,
                          self.source)

    def is_critical_alarm(self, normality: float | None) -> bool:
        """True when this is a critical expectation and ``normality`` is below its threshold."""
        return self.critical is not None and normality is not None and normality < self.critical

    def describe(self) -> dict[str, Any]:
        """The fields of SPEC §4 without ``normality``: id, type, source, subjects, statement."""
        return {"id": self.id, "type": self.type, "source": self.source,
                "subjects": list(self.subjects), "statement": self.statement}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.id!r})"
