"""One rooted exception hierarchy for kb-expect.

Every error the project raises on purpose derives from :class:`KbExpectError`, so a caller
can catch the project's errors without catching programming mistakes. Each class says when
it is raised; each message says what was expected and what came instead.
"""

from __future__ import annotations

__all__ = [
    "KbExpectError",
    "InputError",
    "DistributionError",
    "TreeError",
    "DuplicateIdError",
    "NotFoundError",
    "SourceError",
    "MissingExtraError",
    "UnknownSourceError",
    "SharedDataError",
    "ServiceError",
    "PlanningError",
    "BagError",
]


class KbExpectError(Exception):
    """Root of every error raised on purpose by kb-expect."""


class InputError(KbExpectError, ValueError):
    """Raised when user input (a file, an event, an API argument) is invalid.

    The command line turns it into exit status 2 and one line
    ``error: <file>[:<line>]: <what is wrong>``.

    Parameters
    ----------
    message:
        What was wrong, naming the field and what was expected.
    file:
        The file the input came from, if any.
    line:
        The 1-based line number within ``file``, if known.
    field:
        The dotted path of the offending field (``entities[2].pose.orientation``), if known.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        line: int | None = None,
        field: str | None = None,
    ) -> None:
        self.message = message
        self.file = file
        self.line = line
        self.field = field
        super().__init__(self.render())

    def render(self) -> str:
        """The one-line form used by the command line (without the ``error:`` prefix): white
        space, line breaks included, is folded, so a message quoting input stays one line."""
        where = ""
        if self.file is not None:
            where = self.file if self.line is None else f"{self.file}:{self.line}"
            where += ": "
        what = f"{self.field}: {self.message}" if self.field else self.message
        return " ".join((where + what).split())  # one line, whatever the message held

    def located(self, file: str | None = None, line: int | None = None) -> InputError:
        """A copy of this error with the file and line filled in (keeps what is already set)."""
        return type(self)(
            self.message,
            file=self.file if self.file is not None else file,
            line=self.line if self.line is not None else line,
            field=self.field,
        )


class DistributionError(InputError):
    """Raised when a probability distribution is negative, non-finite, empty, or does not
    sum to 1 within :attr:`kb_expect.base.tolerances.Tolerances.distribution_sum`."""


class TreeError(KbExpectError):
    """Raised when a category tree or pool operation cannot be carried out."""


class DuplicateIdError(TreeError, InputError):
    """Raised when an expectation id or category name would occur twice where it must be
    unique. The tree is left unchanged."""

    def __init__(self, message: str, **kwargs: object) -> None:
        InputError.__init__(self, message, **kwargs)  # type: ignore[arg-type]


class NotFoundError(TreeError, KeyError):
    """Raised when an id or path names nothing in the tree or pool."""

    def __str__(self) -> str:  # KeyError quotes its argument; we want the plain message
        return str(self.args[0]) if self.args else ""


class SourceError(KbExpectError):
    """Raised when a knowledge source cannot be found, loaded or run."""


class MissingExtraError(SourceError, ImportError):
    """Raised when an optional dependency is missing; the message names the extra to install
    (``pip install 'kb-expect[physics]'``)."""


class UnknownSourceError(SourceError, InputError):
    """Raised when a knowledge source name is not registered (``--source nosuch``)."""

    def __init__(self, message: str, **kwargs: object) -> None:
        InputError.__init__(self, message, **kwargs)  # type: ignore[arg-type]


class SharedDataError(KbExpectError, FileNotFoundError):
    """Raised when the third-party data that the tests and benchmarks read (KnowRob's
    ontology, meshes, the stacks benchmark) is found neither in ``$KB_EXPECT_DATA`` nor in
    ``shared/data`` beside the checkout; the message names both places."""


class ServiceError(KbExpectError):
    """Raised by :class:`kb_expect.client.Client` when the reasoning service refuses a request
    (any 4xx or 5xx answer) or cannot be reached at all.

    Parameters
    ----------
    message:
        The whole message: what was asked, and what the service answered or why it could not
        be reached.
    status:
        The HTTP status of the answer (401, 404, 422, ...), ``None`` when no answer came
        (the service is not running, the connection dropped, a timeout).
    error:
        The service's own ``error`` text (``"<field>: <what is wrong>"``, SPEC §6), or the
        connection failure's description when there was no answer.
    """

    def __init__(self, message: str, *, status: int | None = None, error: str = "") -> None:
        self.status = status
        self.error = error or message
        super().__init__(message)


class PlanningError(InputError):
    """Raised by the simulation harness's planner (:mod:`kb_expect.sim.planner`) when a path
    cannot be planned: the start or the goal lies inside an obstacle (inflated by the robot's
    radius) or outside the grid, or no path joins them; ``field`` names which."""


class BagError(InputError):
    """Raised by :mod:`kb_expect.io.bag` when a ROS bag cannot be converted: it is corrupt or
    truncated, a message cannot be decoded, a topic of the topic map is missing from the bag
    or has another type there, or a frame a message needs never connects to the world frame.

    The message names the topic and the 0-based index of the message within that topic (in
    the bag's order), ``/tf message 12``, when the problem is one message's; the command line
    prints ``error: <bag>: /tf message 12: <what is wrong>``.

    Parameters
    ----------
    message:
        What is wrong.
    file:
        The bag.
    topic:
        The topic, if the problem is one topic's.
    index:
        The message's 0-based index within ``topic`` (or within the bag, without a topic).
    field:
        Instead of ``topic`` and ``index``: what the error is about, as it reads.
    """

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 field: str | None = None, topic: str | None = None,
                 index: int | None = None) -> None:
        self.topic = topic
        self.index = index
        if field is None and (topic is not None or index is not None):
            field = " ".join(part for part in (
                topic, None if index is None else f"message {index}") if part)
        super().__init__(message, file=file, line=line, field=field)

    def located(self, file: str | None = None, line: int | None = None) -> BagError:
        """A copy with the bag filled in (keeps what is already set, the topic and index)."""
        copy = BagError(self.message, file=self.file if self.file is not None else file,
                        line=self.line if self.line is not None else line, field=self.field)
        copy.topic, copy.index = self.topic, self.index
        return copy
