"""The naive 'it will fall' judgement on real, labelled block stacks (../shared/data/stacks).

``bench/stacks_naive.py`` scores all 4,157 stacks; here the first 150 stable and 150 unstable
stacks of the main set (README: judge agreement over at least 100 per class) are scored with
the same code. Measured on this subset: precision 0.909, recall 1.0 (150 of 150 unstable
stacks caught, 15 false alarms); over all 4,157: precision 0.937, recall 0.998. The floors
below leave room for the borderline labels (about 0.7 %, README) and nothing more.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from kb_expect.testing import load_script, require_data, shared_data

pytest.importorskip("fcl")

ROOT = Path(__file__).resolve().parents[3]


STACKS = shared_data() / "stacks" / "stacks.npz"


def bench() -> ModuleType:
    return load_script(ROOT / "bench" / "stacks_naive.py", "stacks_naive")


@pytest.fixture(scope="module")
def scored() -> dict[str, object]:
    require_data(STACKS)
    result: dict[str, object] = bench().run(shared_data(), ("stable_configurations_info",
                                                            "unstable_configurations_info"),
                                            limit=150)
    return result


def test_the_subset_is_balanced(scored: dict[str, object]) -> None:
    assert scored["stacks"] == 300
    assert scored["unstable"] == 150


def test_falls_are_caught(scored: dict[str, object]) -> None:
    violated = scored["violated"]
    assert isinstance(violated, dict)
    assert violated["recall"] >= 0.98       # measured 1.0
    assert violated["precision"] >= 0.88    # measured 0.909
    assert violated["tp"] + violated["fn"] == 150


def test_the_strict_reading_trades_recall_for_precision(scored: dict[str, object]) -> None:
    violated, zero = scored["violated"], scored["zero"]
    assert isinstance(violated, dict) and isinstance(zero, dict)
    assert zero["precision"] >= violated["precision"]
    assert zero["recall"] <= violated["recall"]
    assert zero["recall"] >= 0.97           # measured 0.993


def test_a_labelled_stable_stack_is_judged_stable() -> None:
    require_data(STACKS)
    arrays = np.load(STACKS, allow_pickle=False)
    sizes = arrays["boxsize"]
    module = bench()
    # the first stable stack: every box supported, every stack plausible
    assert module.judge(arrays["stable_configurations_info__position"][0],
                        arrays["stable_configurations_info__boxidx"][0], sizes) == 1.0
    assert module.judge(arrays["unstable_configurations_info__position"][0],
                        arrays["unstable_configurations_info__boxidx"][0], sizes) < 1.0
