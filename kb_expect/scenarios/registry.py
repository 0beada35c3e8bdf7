"""The installed scenarios: the ``kb_expect.scenarios`` entry-point group.

A scenario registers like a knowledge source, under the name ``kb-expect demo`` takes::

    [project.entry-points."kb_expect.scenarios"]
    morning = "kb_expect.sources.human_activity.scenario:MorningScenario"

The entry point names a class (or any callable) that makes the scenario with no argument.
Listing the names reads only the installed metadata (:func:`scenario_names`); a scenario's
module is imported when it is loaded (:func:`load_scenario`), so ``kb-expect --help`` costs
no physics library.

Examples
--------
>>> from importlib.metadata import EntryPoint
>>> eps = [EntryPoint("tiny", "fractions:Fraction", SCENARIOS_GROUP)]
>>> scenario_names(eps)
['tiny']
>>> load_scenario("nosuch", eps)
Traceback (most recent call last):
...
kb_expect.errors.InputError: NAME: no scenario 'nosuch' is installed (installed: tiny)
"""

from __future__ import annotations

from collections.abc import Iterable
from importlib.metadata import EntryPoint
from typing import TYPE_CHECKING

from kb_expect.errors import InputError
from kb_expect.plugins.entry import by_name

if TYPE_CHECKING:  # listing the names imports nothing of the simulation
    from kb_expect.scenarios.base import Scenario

__all__ = ["SCENARIOS_GROUP", "scenario_names", "load_scenario"]

SCENARIOS_GROUP = "kb_expect.scenarios"
"""The entry-point group of the scenarios (``kb-expect demo NAME``)."""


def scenario_names(eps: Iterable[EntryPoint] | None = None) -> list[str]:
    """The names of the installed scenarios (or of ``eps``), sorted; no module is imported."""
    return [ep.name for ep in by_name(SCENARIOS_GROUP, "scenario", eps)]


def load_scenario(name: str, eps: Iterable[EntryPoint] | None = None) -> Scenario:
    """The scenario registered as ``name``, made.

    Raises
    ------
    InputError
        ``name`` is not installed (the field is ``NAME``, the command line's argument).
    MissingExtraError
        Its module needs an extra that is not installed (raised by the module itself).
    """
    found = {ep.name: ep for ep in by_name(SCENARIOS_GROUP, "scenario", eps)}
    if name not in found:
        known = ", ".join(sorted(found)) or "none"
        raise InputError(f"no scenario {name!r} is installed (installed: {known})",
                         field="NAME")
    scenario = found[name].load()()
    return scenario  # type: ignore[no-any-return]
