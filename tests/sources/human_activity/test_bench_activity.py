"""``bench/activity.py``'s second evaluation: the forecasts scored by hand on the tiny model,
the visits the source would see, and the two generators told apart by the model.

The tiny model (``helpers.TINY_MODEL``): states s0 = (X, a), s1 = (X, b), s2 = (Y, a),
s3 = (Y, c), pi = [0.75, 0, 0.25, 0], s0 → s1 → s2 → s3 → s0, each state seen at its own
location with 0.8 and at each other with 0.1; dwells (mean, sd) 10 ± 2, 20 ± 5, 4 ± 1,
30 ± 10.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from kb_expect.sources.human_activity import DEFAULT_MODEL
from kb_expect.sources.human_activity.foreign import ForeignNoise, foreign_plan, foreign_stops
from kb_expect.sources.human_activity.generator import Noise, morning_plan, routine_stops
from kb_expect.sources.human_activity.model import load_model
from kb_expect.testing import load_script

from .helpers import write

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    return load_script(ROOT / "bench" / "activity.py", "activity_bench")


def test_the_visits_the_source_would_see(bench: ModuleType) -> None:
    where = bench.stop_map(load_model(DEFAULT_MODEL))
    stops = [("sink", 10.0), ("dishwasher", 20.0), ("bin", 5.0), ("sink", 3.0),
             ("table", 100.0), ("window", 30.0), ("door", 9.0)]
    # the dishwasher is read as the sink, the bin and the window as no location at all
    assert bench.seen_visits(stops, where) == [("sink", 33.0), ("table", 100.0),
                                               ("door", 9.0)]


def test_predictions_by_hand_on_the_tiny_model(bench: ModuleType, tmp_path: Path) -> None:
    """Visits a (10 s), b (20 s), a (4 s).

    At a: alpha ∝ pi · 0.8 = [0.75, 0, 0.25, 0]; next b with 0.75·0.8 + 0.25·0.1 = 0.625,
    c 0.275, a 0.1, so the forecast without a is b 0.625/0.9, c 0.275/0.9: b, right.
    Expected dwell 0.75·10 + 0.25·4 = 8.5, maximum 0.75·14 + 0.25·6 = 12.
    At b: alpha ∝ [0, 0.75·0.8, 0, 0.25·0.1] = [0, 0.96, 0, 0.04]; next a with 0.8, so
    the forecast without b is a 0.8/0.9: right. Dwell 0.96·20 + 0.04·30 = 20.4, maximum
    0.96·30 + 0.04·50 = 30.8.
    At a: alpha = [0.04, 0, 0.96, 0]; dwell 0.04·10 + 0.96·4 = 4.24, maximum 6.32.
    P(a, b, a) = 0.8 · 0.625 · 0.8 = 0.4.
    """
    model_file, _ = write(tmp_path)
    model = load_model(model_file)
    out = bench.predictions([[("a", 10.0), ("b", 20.0), ("a", 4.0)]], model, lambda x: x)
    assert out["visits"] == 3
    assert out["next_top1"] == 1.0
    assert out["next_p"] == pytest.approx((0.625 / 0.9 + 0.8 / 0.9) / 2, abs=1e-4)
    assert out["dwell_within"] == 1.0
    errors = [1.5 / 8.5, 0.4 / 20.4, 0.24 / 4.24]
    assert out["dwell_error"] == pytest.approx(float(np.median(errors)), abs=1e-4)
    assert out["perplexity"] == pytest.approx(0.4 ** (-1 / 3), abs=1e-3)
    # a day the other way round: from a the model expects b, not c; c outlasts its maximum
    late = bench.predictions([[("a", 10.0), ("c", 99.0)]], model, lambda x: x)
    assert late["next_top1"] == 0.0
    assert late["next_p"] == pytest.approx(0.275 / 0.9, abs=1e-4)
    # at c: alpha ∝ [0, 0.75·0.1, 0, 0.25·0.8]; maximum (0.075·30 + 0.2·50) / 0.275 ≈ 44.5 s
    assert late["dwell_within"] == 0.5


def test_sequences_in_model(bench: ModuleType) -> None:
    from kb_expect.sources.human_activity.foreign import FOREIGN_ACTIVITIES
    from kb_expect.sources.human_activity.generator import TRUE_ACTIVITIES

    model = load_model(DEFAULT_MODEL)
    assert bench.sequences_in_model(TRUE_ACTIVITIES, model) == "8 of 8"
    assert bench.sequences_in_model(FOREIGN_ACTIVITIES, model) == "1 of 11"


def test_the_model_tells_the_generators_apart(bench: ModuleType) -> None:
    """On 20 days of each, the model forecasts the first generator's days at least as well
    as its own samples and the foreign days far worse: what 'partly circular' means."""
    model = load_model(DEFAULT_MODEL)
    where = bench.stop_map(model)
    routine, foreign = [], []
    for d in range(20):
        rng = np.random.default_rng([7, 0, d])
        routine.append(routine_stops(morning_plan(rng, Noise()), rng, Noise()))
        rng = np.random.default_rng([7, 4, d])
        foreign.append(foreign_stops(foreign_plan(rng), rng, ForeignNoise()))
    own = bench.predictions(routine, model, where)
    other = bench.predictions(foreign, model, where)
    samples = bench.predictions(bench.model_samples(model, 7, 20), model, where)
    assert own["perplexity"] <= samples["perplexity"] * 1.1
    assert other["perplexity"] > 2 * samples["perplexity"]
    assert other["next_top1"] < own["next_top1"] - 0.3
    assert other["dwell_within"] < own["dwell_within"]


def test_quick_run_reports_both_evaluations(bench: ModuleType, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    bench.main(["--quick", "--out", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert sorted(out["evaluations"]) == ["foreign", "model_samples", "routine"]
    assert len(list((tmp_path / "runs").glob("foreign_*.jsonl"))) == out["foreign_days"] == 3
    for mode in ("raw", "pvalue"):
        figures = out[mode]
        assert len(figures["routine"]) == len(figures["foreign"]) == 3
        # replayed through the monitor, the days that share the model's sequences score
        # well above the ones that do not, in both modes
        assert figures["routine_mean"] > figures["foreign_mean"] + 0.15
    assert out["table1"]["evaluation"] == "foreign" and out["table1"]["paper"] == 0.8
    assert math.isfinite(out["update_ms"])
