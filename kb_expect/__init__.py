"""kb-expect: knowledge-based expectations that let a robot notice an unusual situation.

An *expectation* is explicit knowledge of how the world normally is; validating it gives a
*normality* in [0, 1] or unknown. Expectations are grouped in categories (a Composite of any
depth) and kept in a dynamic pool; validating the pool gives an immutable normality tree
whose leaves say which expectation failed and which knowledge source raised it.

The core imports no physics library: numpy, networkx and PyYAML are its only dependencies.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from kb_expect._version import __version__
from kb_expect.errors import (
                     DistributionError,
                     DuplicateIdError,
                     InputError,
                     KbExpectError,
                     MissingExtraError,
                     NotFoundError,
                     SourceError,
                     TreeError,
                     UnknownSourceError,
)
from kb_expect.expectations.expectation import Expectation, Measurement, Unknown
from kb_expect.expectations.hooks import (
    Always,
    CustomHook,
    OnChange,
    OnEvent,
    OnTrigger,
    Periodic,
    Trigger,
)
from kb_expect.expectations.logical import LogicalExpectation
from kb_expect.expectations.probabilistic import Mode, ProbabilisticExpectation
from kb_expect.expectations.status import Evidence, Status, Validation
from kb_expect.expectations.temporal import (
                     ExponentialDecay,
                     LinearDecay,
                     StepDecay,
                     TemporalExpectation,
)
from kb_expect.plugins.registry import SourceRegistry
from kb_expect.plugins.source import KnowledgeSource, Reads
from kb_expect.tree.category import ExpectationCategory
from kb_expect.tree.combiners import (
                     ConfidenceWeightedMean,
                     Max,
                     Mean,
                     Min,
                     Product,
                     Threshold,
                     WeightedMean,
                     combiner_from_name,
)
from kb_expect.tree.display import check_report, node_to_dict, render_dot, render_text
from kb_expect.tree.nodes import NormalityNode, Violation, diagnose
from kb_expect.tree.pool import ExpectationPool
from kb_expect.tree.views import by_source, by_subject

__all__ = [
    "__version__",
    "Expectation", "Measurement", "Unknown", "Status", "Validation", "Evidence",
    "LogicalExpectation", "TemporalExpectation", "ProbabilisticExpectation", "Mode",
    "LinearDecay", "ExponentialDecay", "StepDecay",
    "ExpectationCategory", "ExpectationPool", "NormalityNode", "Violation", "diagnose",
    "Mean", "WeightedMean", "ConfidenceWeightedMean", "Min", "Max", "Product", "Threshold",
    "combiner_from_name",
    "Always", "Periodic", "OnChange", "OnEvent", "OnTrigger", "Trigger", "CustomHook",
    "KnowledgeSource", "Reads", "SourceRegistry",
    "render_text", "render_dot", "node_to_dict", "check_report", "by_source", "by_subject",
    "KbExpectError", "InputError", "DistributionError", "TreeError", "DuplicateIdError",
    "NotFoundError", "SourceError", "MissingExtraError", "UnknownSourceError",
]

# Running sources on a world (a session, the monitor, worlds and events) is imported when
# one of its names is first asked for (PEP 562): it needs YAML, the scene's shapes and the
# event checks, which ``import kb_expect`` alone does not (about 95 ms instead of 290 ms).
_LAZY = {
    "Session": "kb_expect.runtime.session",
    "Monitor": "kb_expect.runtime.monitor",
    "Snapshot": "kb_expect.runtime.monitor",
    "AlertRule": "kb_expect.runtime.alerts",
    "load_world": "kb_expect.io.world",
    "parse_world": "kb_expect.io.world",
    "Event": "kb_expect.io.events",
    "parse_event": "kb_expect.io.events",
    "event_from_dict": "kb_expect.io.events",
    "apply_event": "kb_expect.io.events",
    "read_events": "kb_expect.io.events",
}
__all__ += list(_LAZY)

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from kb_expect.io.events import Event as Event
    from kb_expect.io.events import apply_event as apply_event
    from kb_expect.io.events import event_from_dict as event_from_dict
    from kb_expect.io.events import parse_event as parse_event
    from kb_expect.io.events import read_events as read_events
    from kb_expect.io.world import load_world as load_world
    from kb_expect.io.world import parse_world as parse_world
    from kb_expect.runtime.alerts import AlertRule as AlertRule
    from kb_expect.runtime.monitor import Monitor as Monitor
    from kb_expect.runtime.monitor import Snapshot as Snapshot
    from kb_expect.runtime.session import Session as Session


def __getattr__(name: str) -> Any:
    """A name of :data:`_LAZY`, imported from its module on first use."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'kb_expect' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # once: the next lookup does not come here
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
