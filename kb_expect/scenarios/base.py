"""The contract of a scenario: what ``kb-expect demo`` needs from one.

A scenario is any object with the attributes and the method of :class:`Scenario` (a
structural protocol: a source's package can provide one without importing this module),
registered in the ``kb_expect.scenarios`` entry-point group under its name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

from kb_expect.sim.recording import Recording

__all__ = ["Scenario", "ProgressCallback"]

ProgressCallback = Callable[[float], None]
"""Told the fraction (0 to 1) of the scenario's simulated time done so far."""


@runtime_checkable
class Scenario(Protocol):
    """One of the paper's scenarios, simulated.

    Attributes
    ----------
    name:
        Its name on the command line (``kitchen``).
    title:
        One line for the figure and the summary ("Kitchen robot bumps the table").
    period:
        Seconds between validations in the replay (the paper validates every 2 s).
    paper:
        ``fnmatch`` patterns of the expectation ids that make the paper's own curve (the
        kitchen's 15 expectations, the patrol's five); the figure draws their mean normality
        beside the normality of every source.
    moments:
        The names of the moments the scenario marks (SPEC §5), in the order they happen.
    """

    name: str
    title: str
    period: float
    paper: tuple[str, ...]
    moments: tuple[str, ...]

    def simulate(self, seed: int, progress: ProgressCallback | None = None) -> Recording:
        """Run the simulation with ``seed`` and return what the robot perceived."""
        ...
