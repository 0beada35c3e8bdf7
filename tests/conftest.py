"""Shared test configuration: the hypothesis profiles.

``kb-expect`` (the default, and what CI runs) is deterministic: the same 150 examples of each
property every run, so a red CI is reproducible and a green one does not depend on luck.

``long`` is for a hand pass hunting rare cases: randomised (a new draw each run, with
hypothesis's example database keeping any failure it finds for the next run) and 2000
examples a property. Select it with the environment variable ``HYPOTHESIS_PROFILE``::

    HYPOTHESIS_PROFILE=long nice -n 19 .venv/bin/python -m pytest tests/core/test_properties.py

The fuzz suite (``tests/fuzz``) has profiles of its own, chosen by ``KB_EXPECT_FUZZ``.

The ontology index cache (:func:`kb_expect.ontology.hierarchy.cache_folder`) points at a fresh
folder
for the session, inherited by every process a test starts: the suite neither writes into the
user's ``~/.cache`` nor depends on what a previous run left there.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

from hypothesis import HealthCheck, settings

settings.register_profile(
    "kb-expect",
    deadline=None,
    derandomize=True,
    max_examples=150,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile(
    "long",
    deadline=None,
    derandomize=False,
    max_examples=2000,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    print_blob=True,
)

PROFILES = ("kb-expect", "long")
_chosen = os.environ.get("HYPOTHESIS_PROFILE", "").strip() or "kb-expect"
if _chosen not in PROFILES:
    raise RuntimeError(f"HYPOTHESIS_PROFILE must be one of {PROFILES}, got {_chosen!r}")
settings.load_profile(_chosen)

_cache = tempfile.mkdtemp(prefix="kb-expect-test-cache-")
os.environ["KB_EXPECT_CACHE"] = _cache
atexit.register(shutil.rmtree, _cache, ignore_errors=True)
