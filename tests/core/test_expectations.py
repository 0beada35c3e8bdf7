"""Expectation types: logical, user-defined, temporal and probabilistic, and ids."""

from __future__ import annotations

import math

import pytest

from kb_expect import (
    DistributionError,
    Expectation,
    ExponentialDecay,
    InputError,
    LinearDecay,
    LogicalExpectation,
    Measurement,
    Mode,
    ProbabilisticExpectation,
    Status,
    StepDecay,
    TemporalExpectation,
    Unknown,
)
from kb_expect.base.tolerances import DEFAULT_TOLERANCES

from .helpers import logical

# ---------------------------------------------------------------------------------------------
# LogicalExpectation
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("holds, expected", [(True, 1.0), (False, 0.0)])
def test_logical_constant(holds: bool, expected: float) -> None:
    v = logical("paper:c", holds).validate(None, 2.5)
    assert v.status is Status.VALID
    assert v.normality == expected
    assert v.time == 2.5
    assert v.source == "paper"


def test_logical_predicate_reads_the_scene_at_validation_time() -> None:
    scene = {"cup_on_table": True}
    e = logical("paper:cup_on_table", lambda s, t: s["cup_on_table"])
    assert e.validate(scene, 0.0).normality == 1.0
    scene["cup_on_table"] = False
    v = e.validate(scene, 1.0)
    assert v.normality == 0.0
    assert v.status is Status.VALID
    assert v.evidence == "does not hold"


def test_logical_predicate_receives_scene_and_time() -> None:
    seen = []
    e = logical("paper:x", lambda s, t: seen.append((s, t)) or True)
    e.validate("SCENE", 7.0)
    assert seen == [("SCENE", 7.0)]


@pytest.mark.parametrize("value, expected", [(True, 1.0), (False, 0.0)])
def test_logical_tuple_gives_evidence(value: bool, expected: float) -> None:
    e = logical("paper:x", lambda s, t: (value, "measured by hand"))
    v = e.validate(None, 0.0)
    assert v.normality == expected
    assert v.evidence == "measured by hand"


def test_logical_none_is_unready() -> None:
    v = logical("paper:x", lambda s, t: None).validate(None, 0.0)
    assert v.status is Status.UNREADY
    assert v.normality is None
    assert not v.known and not v.violated


def test_logical_predicate_raising_is_failed_and_never_raises() -> None:
    def boom(scene: object, t: float) -> bool:
        raise RuntimeError("sensor exploded")

    v = logical("paper:x", boom).validate(None, 0.0)
    assert v.status is Status.FAILED
    assert v.normality is None
    assert "sensor exploded" in v.evidence
    assert "RuntimeError" in v.evidence


@pytest.mark.parametrize("bad", [1, 0.0, "yes", [True]])
def test_logical_non_bool_result_is_failed(bad: object) -> None:
    v = logical("paper:x", lambda s, t: bad).validate(None, 0.0)
    assert v.status is Status.FAILED
    assert v.normality is None


def test_logical_holds_must_be_bool_or_callable() -> None:
    with pytest.raises(InputError, match="holds"):
        LogicalExpectation("paper:x", "s", holds=1)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# A user-defined expectation type
# ---------------------------------------------------------------------------------------------


class Returns(Expectation):
    """A user type implementing only ``measure``: returns whatever it was given."""

    type = "returns"

    def __init__(self, result: object, **kwargs: object) -> None:
        super().__init__("user:returns", "returns a fixed result", **kwargs)  # type: ignore[arg-type]
        self.result = result

    def measure(self, scene: object, t: float) -> Measurement | Unknown:
        return self.result  # type: ignore[return-value]


def test_user_type_implementing_only_measure() -> None:
    class Dry(Expectation):
        type = "dryness"

        def measure(self, scene: dict, t: float) -> Measurement:
            return Measurement(0.0 if scene["wet"] else 1.0, f"wet={scene['wet']}")

    e = Dry("house:dry(floor)", "the floor is dry", subjects=["floor"])
    assert e.validate({"wet": False}, 1.0) == (1.0, Status.VALID, "wet=False", 1.0, "house")
    assert e.validate({"wet": True}, 2.0).normality == 0.0
    assert e.describe() == {"id": "house:dry(floor)", "type": "dryness", "source": "house",
                            "subjects": ["floor"], "statement": "the floor is dry"}


def test_user_type_fractional_measurement() -> None:
    v = Returns(Measurement(0.3, "a third-ish")).validate(None, 0.0)
    assert v.status is Status.VALID and v.normality == 0.3


def test_user_type_int_measurement_becomes_float() -> None:
    v = Returns(Measurement(1, "int one")).validate(None, 0.0)
    assert v.normality == 1.0 and isinstance(v.normality, float)


@pytest.mark.parametrize("value", [1.7, -0.2, math.nan, math.inf, -math.inf, "0.5", True,
                                   False, None])
def test_user_type_nonsense_measurement_is_failed(value: object) -> None:
    v = Returns(Measurement(value, "nonsense")).validate(None, 0.0)  # type: ignore[arg-type]
    assert v.status is Status.FAILED
    assert v.normality is None


@pytest.mark.parametrize("value", [1.7, math.nan, "0.5", True, 0.5, None, (0.5, "x")])
def test_user_type_returning_a_bare_value_is_failed(value: object) -> None:
    # measure() must return a Measurement or an Unknown; a bare number (even a good one) or
    # a plain tuple is nonsense
    v = Returns(value).validate(None, 0.0)
    assert v.status is Status.FAILED
    assert v.normality is None


def test_user_type_rounding_overshoot_is_clipped() -> None:
    eps = DEFAULT_TOLERANCES.normality_eps
    assert Returns(Measurement(1.0 + eps / 2, "")).validate(None, 0.0).normality == 1.0
    assert Returns(Measurement(-eps / 2, "")).validate(None, 0.0).normality == 0.0


@pytest.mark.parametrize("status", [Status.STALE, Status.UNREADY, Status.FAILED])
def test_user_type_unknown_keeps_its_status(status: Status) -> None:
    v = Returns(Unknown("camera frame is 3 s old", status)).validate(None, 4.0)
    assert v.status is status
    assert v.normality is None
    assert v.evidence == "camera frame is 3 s old"


def test_user_type_unknown_claiming_valid_is_failed() -> None:
    v = Returns(Unknown("says valid", Status.VALID)).validate(None, 0.0)
    assert v.status is Status.FAILED and v.normality is None


def test_user_type_measure_raising_is_failed() -> None:
    class Broken(Expectation):
        def measure(self, scene: object, t: float) -> Measurement:
            return Measurement(scene["missing"], "")  # type: ignore[index]

    v = Broken("user:broken", "broken").validate({}, 0.0)
    assert v.status is Status.FAILED
    assert "KeyError" in v.evidence and "missing" in v.evidence


def test_user_type_is_ready_false_is_unready() -> None:
    class NotYet(Expectation):
        def is_ready(self, scene: object, t: float) -> bool:
            return t >= 5.0

        def measure(self, scene: object, t: float) -> Measurement:
            return Measurement(1.0, "ok")

    e = NotYet("user:later", "later")
    assert e.validate(None, 1.0).status is Status.UNREADY
    assert e.validate(None, 5.0).normality == 1.0


def test_expectation_without_measure_cannot_be_instantiated() -> None:
    class NoMeasure(Expectation):
        pass

    with pytest.raises(TypeError):
        NoMeasure("user:x", "x")  # type: ignore[abstract]


# ---------------------------------------------------------------------------------------------
# ids, sources and other constructor arguments
# ---------------------------------------------------------------------------------------------


def test_source_defaults_to_the_id_prefix_and_name_to_the_rest() -> None:
    e = logical("naive_physics:supported(cup_1)")
    assert e.source == "naive_physics"
    assert e.name == "supported(cup_1)"
    assert e.validate(None, 0.0).source == "naive_physics"


def test_explicit_matching_source_and_name() -> None:
    e = logical("geometry:inside(cup,box)", source="geometry", name="cup in box")
    assert e.source == "geometry" and e.name == "cup in box"


def test_mismatched_source_is_refused() -> None:
    with pytest.raises(InputError, match="must begin with its source") as info:
        logical("geometry:x", source="naive_physics")
    assert info.value.field == "id"


@pytest.mark.parametrize("bad", ["no_colon", ":x", "src:", "src: x", "1src:x", "sr c:x", "",
                                 "src:x y", 42, None])
def test_malformed_id_is_refused(bad: object) -> None:
    with pytest.raises(InputError):
        logical(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("good", ["a:b", "naive_physics:supported(cup_1)", "my-src.v2:x:y",
                                  "_s:on(a,b)"])
def test_wellformed_ids_are_accepted(good: str) -> None:
    assert logical(good).id == good


@pytest.mark.parametrize("bad", [0, 0.0, -0.1, 1.5, math.nan, "0.5"])
def test_critical_must_be_a_threshold_in_0_1(bad: object) -> None:
    with pytest.raises(InputError, match="critical"):
        logical("a:b", critical=bad)


@pytest.mark.parametrize("bad", ["", None, 3])
def test_statement_must_be_a_non_empty_string(bad: object) -> None:
    with pytest.raises(InputError, match="statement"):
        LogicalExpectation("a:b", bad, holds=True)  # type: ignore[arg-type]


def test_input_error_is_a_value_error_and_renders_field() -> None:
    with pytest.raises(ValueError) as info:
        logical("bad")
    assert str(info.value).startswith("id: ")


def test_is_critical_alarm() -> None:
    e = logical("a:b", critical=0.5)
    assert e.is_critical_alarm(0.49)
    assert not e.is_critical_alarm(0.5)
    assert not e.is_critical_alarm(None)
    assert not logical("a:c").is_critical_alarm(0.0)


# ---------------------------------------------------------------------------------------------
# TemporalExpectation
# ---------------------------------------------------------------------------------------------


def cupboard(**kwargs: object) -> TemporalExpectation:
    kwargs.setdefault("since", 0.0)
    return TemporalExpectation("paper:duration(cupboard)",
                               "the person stays at the cupboard 4 s", duration=4.0,
                               **kwargs)  # type: ignore[arg-type]


def test_paper_cupboard_duration_default_linear_decay() -> None:
    # T = 4 s: 1 up to T, then linear from 1 at 4 s to 0 at 8 s -> 6 s is halfway
    e = cupboard()
    assert [e.validate(None, t).normality for t in (3.0, 4.0, 6.0, 8.0)] == [1.0, 1.0, 0.5, 0.0]
    assert e.validate(None, 5.0).normality == pytest.approx(0.75)
    assert e.validate(None, 100.0).normality == 0.0
    assert e.validate(None, 3.0).status is Status.VALID


def test_temporal_since_other_than_zero() -> None:
    e = cupboard(since=10.0)  # began at 10 s: 16 s is 6 s in
    assert e.validate(None, 16.0).normality == 0.5


def test_temporal_before_it_began_is_unready() -> None:
    v = cupboard(since=10.0).validate(None, 5.0)
    assert v.status is Status.UNREADY and v.normality is None


def test_linear_decay_slack_half_reaches_zero_at_one_and_a_half_T() -> None:
    e = cupboard(decay=LinearDecay(slack=0.5))
    assert e.validate(None, 4.0).normality == 1.0
    assert e.validate(None, 5.0).normality == pytest.approx(0.5)  # x = 1.25
    assert e.validate(None, 6.0).normality == 0.0  # x = 1.5
    assert e.validate(None, 7.0).normality == 0.0


def test_exponential_decay_half_life() -> None:
    e = cupboard(decay=ExponentialDecay(half_life=0.5))
    assert e.validate(None, 4.0).normality == 1.0
    assert e.validate(None, 6.0).normality == pytest.approx(0.5, abs=1e-12)  # 1.5 T
    assert e.validate(None, 8.0).normality == pytest.approx(0.25, abs=1e-12)  # 2 T
    assert e.validate(None, 12.0).normality == pytest.approx(1 / 16, abs=1e-12)  # 3 T


@pytest.mark.parametrize("x", [1.0001, 2.0, 5.0, 20.0, 100.0, 1000.0, 1e6])
def test_exponential_decay_is_never_zero(x: float) -> None:
    # documented: "halves every half_life·T past T; never 0" -- a very long overstay is
    # still not as abnormal as something that cannot happen
    d = ExponentialDecay(half_life=0.5)
    assert 0.0 < d(x) < 1.0


def test_step_decay_default_staircase() -> None:
    e = cupboard(decay=StepDecay())
    expected = {4.0: 1.0,    # T
                4.4: 0.75,   # 1.1 T
                5.0: 0.75,   # 1.25 T (bound included)
                5.6: 0.5,    # 1.4 T
                6.0: 0.5,    # 1.5 T
                8.0: 0.25,   # 2 T
                8.4: 0.0}    # 2.1 T
    for t, value in expected.items():
        assert e.validate(None, t).normality == value, t


def test_step_decay_custom_steps_and_validation() -> None:
    d = StepDecay(steps=((2.0, 0.6),), after=0.1)
    assert d(1.5) == 0.6 and d(2.0) == 0.6 and d(2.01) == 0.1
    with pytest.raises(InputError):
        StepDecay(steps=((1.5, 0.5), (1.2, 0.2)))  # decreasing bounds
    with pytest.raises(InputError):
        StepDecay(steps=((1.0, 0.5),))  # a bound must exceed 1
    with pytest.raises(InputError):
        StepDecay(steps=((1.5, 1.5),))  # a value outside [0, 1]


@pytest.mark.parametrize("bad", [0, -1, math.nan, math.inf])
def test_decay_parameters_must_be_positive(bad: float) -> None:
    with pytest.raises(InputError):
        LinearDecay(slack=bad)
    with pytest.raises(InputError):
        ExponentialDecay(half_life=bad)


def test_since_function_returning_none_is_unready() -> None:
    state: dict[str, float | None] = {"arrived": None}
    e = cupboard(since=lambda scene, t: scene["arrived"])
    v = e.validate(state, 3.0)
    assert v.status is Status.UNREADY and v.normality is None
    state["arrived"] = 1.0
    assert e.validate(state, 7.0).normality == 0.5  # 6 s in of 4 s


@pytest.mark.parametrize("bad", [0, 0.0, -1, math.nan, math.inf, True, "4"])
def test_temporal_invalid_duration(bad: object) -> None:
    with pytest.raises(InputError, match="duration"):
        TemporalExpectation("paper:d", "d", duration=bad, since=0.0)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_temporal_invalid_since(bad: float) -> None:
    with pytest.raises(InputError, match="since"):
        TemporalExpectation("paper:d", "d", duration=1.0, since=bad)


def test_temporal_at_the_moment_it_begins_is_met() -> None:
    # elapsed 0 (t equal to since) is a situation just begun, not one still to come; and
    # half a second in is well within T
    e = cupboard(since=10.0)
    assert e.validate(None, 10.0).normality == 1.0
    assert e.validate(None, 10.0).status is Status.VALID
    assert e.validate(None, 10.5).normality == 1.0


def test_temporal_evidence_names_the_time_held_and_the_decay() -> None:
    e = cupboard()
    assert e.validate(None, 3.0).evidence == "held 3 s of an expected 4 s"
    assert e.validate(None, 4.0).evidence == "held 4 s of an expected 4 s"  # x = 1: no decay
    assert e.validate(None, 6.0).evidence == "held 6 s of an expected 4 s (linear decay)"
    assert cupboard(decay=StepDecay()).validate(None, 4.4).evidence == \
        "held 4.4 s of an expected 4 s (step decay)"
    assert cupboard(since=10.0).validate(None, 5.0).evidence == \
        "the situation begins at 10 s, after t = 5 s"
    # validate() asks is_ready() first ("not ready yet"); measure() says why on its own
    waiting = cupboard(since=lambda scene, t: None)
    assert waiting.validate(None, 3.0).evidence == "not ready yet"
    unknown = waiting.measure(None, 3.0)
    assert isinstance(unknown, Unknown) and unknown.reason == "the situation has not begun"


def test_temporal_since_function_is_asked_at_the_time_of_validation() -> None:
    # a start that depends on t (here: "began 6 s before now" would be 0.5 for T = 4) and a
    # start that is known only from t = 2 on
    seen: list[float] = []

    def since(scene: object, t: float) -> float | None:
        seen.append(t)
        return t - 6.0 if t >= 2.0 else None

    e = cupboard(since=since)
    assert e.validate(None, 1.0).status is Status.UNREADY
    assert e.validate(None, 7.0).normality == 0.5
    assert seen and all(t in (1.0, 7.0) for t in seen)


def test_temporal_passes_the_common_options_on() -> None:
    e = cupboard(critical=0.5, subjects=("person_1",))
    assert e.critical == 0.5 and e.subjects == ("person_1",)


def test_decay_errors_name_their_field() -> None:
    for make, field in ((lambda: LinearDecay(slack=0), "decay.slack"),
                        (lambda: ExponentialDecay(half_life=-1), "decay.half_life"),
                        (lambda: TemporalExpectation("paper:d", "d", duration=0, since=0.0),
                         "duration")):
        with pytest.raises(InputError) as info:
            make()
        assert info.value.field == field
    with pytest.raises(InputError) as info:
        TemporalExpectation("paper:d", "d", duration=1.0, since=math.inf)
    assert info.value.field == "since" and info.value.message == "must be a finite time, got inf"


def test_step_decay_bounds_of_its_values() -> None:
    # values and ``after`` may be 0 or 1 (the ends of [0, 1]), not beyond
    assert StepDecay(steps=((1.5, 0.0), (2.0, 1.0)), after=1.0)(1.2) == 0.0
    assert StepDecay(steps=((1.5, 0.0),), after=0.0)(3.0) == 0.0
    for steps, after in ((((1.5, -0.1),), 0.0), (((1.5, 0.5),), 1.5), (((1.5, 0.5),), -0.5)):
        with pytest.raises(InputError) as info:
            StepDecay(steps=steps, after=after)
        assert info.value.field == "decay.steps"
        assert info.value.message == "step values must lie in [0, 1]"
    with pytest.raises(InputError) as info:
        StepDecay(steps=((1.5, 0.5), (1.2, 0.2)))
    assert info.value.field == "decay.steps"
    assert info.value.message == "step bounds must increase and exceed 1, got [1.5, 1.2]"


# ---------------------------------------------------------------------------------------------
# ProbabilisticExpectation
# ---------------------------------------------------------------------------------------------

# Section 5 of Karg & Kirsch: where the person goes next, under two distributions. D1 is
# the paper's first one (a confident prediction). D2 is the second one as this repository
# has always stated it (README, this test): a prediction spread over two likely outcomes.
D1 = {"refrigerator": 0.75, "oven": 0.15, "drawer": 0.05, "table": 0.05}
D2 = {"refrigerator": 0.4, "oven": 0.4, "drawer": 0.15, "table": 0.05}


def prob(distribution: object, observed: object = "refrigerator", mode: object = "raw",
         **kwargs: object) -> ProbabilisticExpectation:
    return ProbabilisticExpectation("paper:next", "the next location", distribution=distribution,
                                    observed=observed, mode=mode, **kwargs)  # type: ignore[arg-type]


def n(e: ProbabilisticExpectation) -> float | None:
    return e.validate(None, 0.0).normality


@pytest.mark.parametrize("mode, in_d1, in_d2", [
    ("raw", 0.75, 0.4),      # P(refrigerator)
    ("pvalue", 1.0, 1.0),    # the most probable outcome (tied in D2) scores 1
    ("relative", 1.0, 1.0),  # P / max P
])
def test_paper_section5_refrigerator(mode: str, in_d1: float, in_d2: float) -> None:
    assert n(prob(D1, mode=mode)) == pytest.approx(in_d1, abs=1e-12)
    assert n(prob(D2, mode=mode)) == pytest.approx(in_d2, abs=1e-12)


def test_mode_enum_accepted() -> None:
    assert n(prob(D2, mode=Mode.PVALUE)) == pytest.approx(1.0)
    assert prob(D2, mode="relative").mode is Mode.RELATIVE


def test_pvalue_of_unlikely_outcomes() -> None:
    # table: only table itself (0.05) is at most as likely
    assert n(prob(D2, "table", "pvalue")) == pytest.approx(0.05, abs=1e-12)
    # drawer: drawer 0.15 + table 0.05
    assert n(prob(D2, "drawer", "pvalue")) == pytest.approx(0.2, abs=1e-12)
    # in D1 oven: oven 0.15 + drawer 0.05 + table 0.05
    assert n(prob(D1, "oven", "pvalue")) == pytest.approx(0.25, abs=1e-12)
    # in D1 drawer and table tie at 0.05: each counts the other -> 0.1
    assert n(prob(D1, "drawer", "pvalue")) == pytest.approx(0.1, abs=1e-12)
    assert n(prob(D1, "table", "pvalue")) == pytest.approx(0.1, abs=1e-12)


def test_pvalue_counts_outcomes_tied_to_rounding_as_tied() -> None:
    # 0.1 + 0.2 is 0.30000000000000004, one unit in the last place above 0.3: the two
    # outcomes are meant to be equally likely (a learned model sums such terms), so each
    # counts the other as "at most as likely", and they score the same
    tied = {"a": 0.1 + 0.2, "b": 0.3, "c": 0.4}
    assert tied["a"] > tied["b"]
    assert n(prob(tied, "b", "pvalue")) == pytest.approx(0.6, abs=1e-12)
    assert n(prob(tied, "a", "pvalue")) == pytest.approx(0.6, abs=1e-12)
    # the slack is a relative 1e-12: an outcome likelier by a relative 1e-9 is likelier
    # and it is inclusive: an outcome exactly at the slack's edge is tied
    edge = 0.3 * (1.0 + 1e-12)
    assert n(prob({"a": edge, "b": 0.3, "c": 0.4}, "b", "pvalue")) == \
        pytest.approx(0.6, abs=1e-12)
    apart = {"a": 0.3 * (1 + 1e-9), "b": 0.3, "c": 0.4 - 0.3e-9}
    assert n(prob(apart, "b", "pvalue")) == pytest.approx(0.3, abs=1e-12)
    assert n(prob(apart, "a", "pvalue")) == pytest.approx(0.6 + 0.3e-9, abs=1e-12)


def test_relative_of_drawer() -> None:
    assert n(prob(D2, "drawer", "relative")) == pytest.approx(0.15 / 0.4)
    assert n(prob(D2, "drawer", "relative")) == pytest.approx(0.375, abs=1e-12)
    assert n(prob(D1, "table", "relative")) == pytest.approx(0.05 / 0.75, abs=1e-12)


@pytest.mark.parametrize("mode", ["raw", "pvalue", "relative"])
def test_unlisted_outcome_scores_zero(mode: str) -> None:
    e = prob(D2, "bathroom", mode)
    v = e.validate(None, 0.0)
    assert v.status is Status.VALID and v.normality == 0.0
    assert e.probability("bathroom") == 0.0
    assert e.surprise("bathroom") == math.inf


def entropy(d: dict[str, float]) -> float:
    """H(d) in nats, written out term by term (0 log 0 = 0)."""
    return -sum(p * math.log(p) for p in d.values() if p > 0)


def test_confidence_of_the_papers_distributions() -> None:
    # 1 − H/log 4: D1 is confident (H = 0.7999 nats), D2 spread over two outcomes (1.1674)
    h1 = -(0.75 * math.log(0.75) + 0.15 * math.log(0.15) + 2 * 0.05 * math.log(0.05))
    h2 = -(2 * 0.4 * math.log(0.4) + 0.15 * math.log(0.15) + 0.05 * math.log(0.05))
    assert entropy(D1) == pytest.approx(h1, abs=1e-15)
    assert prob(D1).confidence == pytest.approx(1 - h1 / math.log(4), abs=1e-15)
    assert prob(D2).confidence == pytest.approx(1 - h2 / math.log(4), abs=1e-15)
    assert round(prob(D1).confidence, 4) == 0.4230
    assert round(prob(D2).confidence, 4) == 0.1579
    assert prob(D1).confidence > prob(D2).confidence


def test_confidence_does_not_depend_on_the_outcome_or_the_mode() -> None:
    c = prob(D2).confidence
    for observed in ("refrigerator", "table", "bathroom"):
        for mode in ("raw", "pvalue", "relative"):
            assert prob(D2, observed, mode).confidence == c
    unobserved = ProbabilisticExpectation("paper:next", "n", distribution=D2,
                                          observe=lambda s, t: None)
    assert unobserved.confidence == c  # known before the outcome is


@pytest.mark.parametrize("distribution, expected", [
    ({"only": 1.0}, 1.0),                       # one outcome: certain
    ({"a": 1.0, "b": 0.0}, 1.0),                # all the probability on one of two
    ({"a": 0.5, "b": 0.5}, 0.0),                # uniform: says nothing
    ({"a": 0.25, "b": 0.25, "c": 0.25, "d": 0.25}, 0.0),
    ({"a": 0.9, "b": 0.1}, 1 - (-(0.9 * math.log(0.9) + 0.1 * math.log(0.1))) / math.log(2)),
])
def test_confidence_bounds(distribution: dict[str, float], expected: float) -> None:
    e = prob(distribution, observed="a" if "a" in distribution else "only")
    assert e.confidence == pytest.approx(expected, abs=1e-15)
    assert 0.0 <= e.confidence <= 1.0


def test_confidence_of_a_uniform_distribution_stays_in_range() -> None:
    # H / log 3 of a uniform three-way split rounds just below 1: the confidence is 2e-16,
    # never negative
    third = 1 / 3
    c = prob({"a": third, "b": third, "c": third}, observed="a").confidence
    assert 0.0 <= c < 1e-15


def test_confidence_of_other_types_is_one() -> None:
    assert logical("paper:c", True).confidence == 1.0
    assert TemporalExpectation("paper:t", "t", duration=2.0, since=0.0).confidence == 1.0


def test_surprise_in_nats() -> None:
    e = prob(D2)
    assert e.surprise("refrigerator") == pytest.approx(-math.log(0.4))
    assert e.surprise("table") == pytest.approx(math.log(20))
    certain = prob({"a": 1.0}, observed="a")
    assert math.copysign(1.0, certain.surprise("a")) == 1.0  # 0, not -0 ("-0 nats")
    assert "surprise 0 nats" in certain.measure(None, 0.0).evidence


@pytest.mark.parametrize("bad", [
    {"a": -0.1, "b": 1.1},
    {"a": math.nan, "b": 0.5},
    {"a": math.inf},
    {"a": 0.5, "b": 0.4},          # sums to 0.9
    {"a": 0.6, "b": 0.5},          # sums to 1.1
    {},
    [("a", 1.0)],
    "a",
    None,
    {"a": True},
    {"a": "1.0"},
])
def test_bad_distributions_are_refused(bad: object) -> None:
    with pytest.raises(DistributionError) as info:
        prob(bad, observed="a")
    assert isinstance(info.value, InputError)
    assert "distribution" in str(info.value)
    assert info.value.field == "distribution"


def test_distribution_sum_within_tolerance_is_accepted() -> None:
    assert DEFAULT_TOLERANCES.distribution_sum == 1e-6
    e = prob({"a": 0.5, "b": 0.5 + 1e-9}, observed="a")
    assert n(e) == 0.5
    with pytest.raises(DistributionError):
        prob({"a": 0.5, "b": 0.5 + 1e-5}, observed="a")


@pytest.mark.parametrize("bad, message", [
    ({"a": math.nan, "b": 0.5}, "P('a') must be a finite number, got nan"),
    ({"a": 1.5, "b": -0.5}, "P('b') must not be negative, got -0.5"),
    ({"a": 0.5, "b": 0.4}, "probabilities must sum to 1 (within 1e-06), they sum to 0.9"),
    ({}, "must be a non-empty mapping of outcomes to probabilities, got {}"),
])
def test_bad_distributions_say_what_is_wrong(bad: dict, message: str) -> None:
    with pytest.raises(DistributionError) as info:
        prob(bad, observed="a")
    assert info.value.message == message


def test_a_distribution_may_give_an_outcome_no_probability() -> None:
    e = prob({"a": 1.0, "b": 0.0}, observed="b", mode="pvalue")
    assert n(e) == 0.0 and e.probability("b") == 0.0


def test_the_sum_tolerance_is_inclusive() -> None:
    from kb_expect.expectations.probabilistic import check_distribution

    # 0.75 is exactly 0.25 from 1: accepted with a tolerance of 0.25, refused with less
    assert check_distribution({"a": 0.5, "b": 0.25}, tolerance=0.25) == {"a": 0.5, "b": 0.25}
    with pytest.raises(DistributionError):
        check_distribution({"a": 0.5, "b": 0.25}, tolerance=0.2499)


def test_a_pvalue_never_exceeds_one() -> None:
    # the probabilities may sum to a little more than 1 (within the tolerance): the most
    # probable outcome still scores exactly 1, not 1 + 1e-7
    e = prob({"a": 0.5, "b": 0.5 + 1e-7}, observed="b", mode="pvalue")
    assert e.score("b") == 1.0 and n(e) == 1.0


def test_probabilistic_evidence_and_reasons() -> None:
    assert prob(D2, "drawer", "pvalue").validate(None, 0.0).evidence == \
        "observed drawer: P = 0.15, surprise 1.9 nats (pvalue)"
    e = ProbabilisticExpectation("paper:next", "n", distribution=D2, observe=lambda s, t: None)
    unknown = e.measure(None, 0.0)
    assert isinstance(unknown, Unknown) and unknown.reason == "the outcome is not observed yet"
    with pytest.raises(InputError) as info:
        prob(D2, mode="bayesian")
    assert info.value.field == "mode"
    assert info.value.message == \
        "must be one of ['raw', 'pvalue', 'relative'], got 'bayesian'"


def test_distribution_is_copied() -> None:
    d = dict(D2)
    e = prob(d)
    d["refrigerator"] = 0.0
    assert n(e) == 0.4


def test_observe_function() -> None:
    scene: dict[str, str | None] = {"went_to": None}
    e = ProbabilisticExpectation("paper:next", "the next location", distribution=D2,
                                 observe=lambda s, t: s["went_to"], mode="pvalue")
    v = e.validate(scene, 0.0)
    assert v.status is Status.UNREADY and v.normality is None
    scene["went_to"] = "drawer"
    assert e.validate(scene, 1.0).normality == pytest.approx(0.2)


def test_probabilistic_passes_the_common_options_on() -> None:
    # found by mutation testing: only the property test over random trees (its critical
    # probabilistic leaves) caught these options being dropped
    e = prob(D2, critical=0.5, subjects=("person_1",))
    assert e.critical == 0.5 and e.subjects == ("person_1",)


def test_observe_is_asked_at_the_time_of_validation() -> None:
    # the outcome may depend on the time: nothing is observed before t = 5, then the oven
    e = ProbabilisticExpectation("paper:next", "the next location", distribution=D2,
                                 observe=lambda s, t: "oven" if t >= 5.0 else None,
                                 mode="relative")
    assert e.validate(None, 1.0).status is Status.UNREADY
    assert e.outcome(None, 7.0) == "oven" and e.validate(None, 7.0).normality == 1.0


def test_observe_and_observed_together_is_refused() -> None:
    with pytest.raises(InputError, match="observe") as info:
        ProbabilisticExpectation("paper:next", "n", distribution=D2, observed="oven",
                                 observe=lambda s, t: "oven")
    assert info.value.field == "observe"
    assert info.value.message == "give either observe or observed, not both"


def test_unknown_mode_is_refused() -> None:
    with pytest.raises(InputError, match="mode"):
        prob(D2, mode="bayesian")


# ---------------------------------------------------------------------------------------------
# Deferred evidence
# ---------------------------------------------------------------------------------------------


def test_deferred_evidence_is_formatted_only_when_read_and_reads_as_text_everywhere() -> None:
    from kb_expect import Evidence, ExpectationCategory, ExpectationPool, check_report

    calls: list[float] = []

    def gap_text(d: float) -> str:
        calls.append(d)
        return f"{d:.3f} m from its place"

    class Gap(Expectation):
        type = "graded"

        def measure(self, scene: object, t: float) -> Measurement:
            return Measurement(0.25, Evidence(gap_text, 0.0125))

    pool = ExpectationPool(ExpectationCategory("situation"))
    pool.add(Gap("demo:gap(cup)", "the cup is in its place", subjects=("cup",)))
    tree = pool.validate(None, 1.0)
    assert calls == []  # validated, not yet read
    leaf = tree.find("demo:gap(cup)")
    assert leaf is not None and leaf.validation is not None
    assert isinstance(leaf.validation.detail, Evidence)
    assert leaf.evidence == leaf.validation.evidence == "0.013 m from its place"
    report = check_report("w", 1.0, tree)
    assert report["tree"]["children"][0]["evidence"] == "0.013 m from its place"
    assert report["violations"][0]["evidence"] == "0.013 m from its place"
    assert calls == [0.0125] * len(calls) and len(calls) >= 3
    assert f"({leaf.validation.detail})" == "(0.013 m from its place)"
    assert Evidence(gap_text, 0.0125) == leaf.validation.detail
    assert Evidence(gap_text, 0.5) != leaf.validation.detail
