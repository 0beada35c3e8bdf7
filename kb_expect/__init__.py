"""kb-expect: knowledge-based expectations that let a robot notice an unusual situation.

An *expectation* is explicit knowledge of how the world normally is; validating it gives a
*normality* in [0, 1] or unknown. Expectations are grouped in categories (a Composite of any
depth) and kept in a dynamic pool; validating the pool gives an immutable normality tree
whose leaves say which expectation failed and which knowledge source raised it.

The core imports no physics library: numpy, networkx and PyYAML are its only dependencies.
"""

from __future__ import annotations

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
from kb_expect.expectations.hooks import Always, OnChange, OnEvent, OnTrigger, Periodic, Trigger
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
    "Mean", "WeightedMean", "Min", "Max", "Product", "Threshold", "combiner_from_name",
    "Always", "Periodic", "OnChange", "OnEvent", "OnTrigger", "Trigger",
    "KnowledgeSource", "Reads", "SourceRegistry",
    "render_text", "render_dot", "node_to_dict", "check_report", "by_source", "by_subject",
    "KbExpectError", "InputError", "DistributionError", "TreeError", "DuplicateIdError",
    "NotFoundError", "SourceError", "MissingExtraError", "UnknownSourceError",
]
