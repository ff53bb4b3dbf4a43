"""Acceptance gates (rtahs.acceptance): the verdicts at and around each kind of bound, per run and
per group, and what a gate does with nothing to test."""

from __future__ import annotations

import math

import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rtahs.acceptance import FAIL, MARGINAL, PASS, check, evaluate
from rtahs.acceptance import GateSpec


def gate(**fields) -> GateSpec:
    return GateSpec.model_validate({"name": "g", "metric": "x"} | fields)


@pytest.mark.parametrize("fields, value, expected", [
    ({"at_most": 1.0}, 0.5, PASS), ({"at_most": 1.0}, 0.95, MARGINAL), ({"at_most": 1.0}, 1.0, MARGINAL), ({"at_most": 1.0}, 1.01, FAIL),
    ({"at_least": 2.0}, 2.5, PASS), ({"at_least": 2.0}, 2.1, MARGINAL), ({"at_least": 2.0}, 1.99, FAIL),
    ({"within": [1.4, 2.2]}, 1.8, PASS), ({"within": [1.4, 2.2]}, 1.45, MARGINAL), ({"within": [1.4, 2.2]}, 2.21, FAIL),
    ({"reference": 18.0, "tolerance": 1.0}, 18.5, PASS), ({"reference": 18.0, "tolerance": 1.0}, 17.05, MARGINAL),
    ({"reference": 18.0, "tolerance": 1.0}, 19.2, FAIL), ({"at_most": 1.0}, math.nan, FAIL),
])
def test_verdict_of_one_value(fields, value, expected):
    assert check(gate(**fields), value).verdict == expected


def test_against_a_column_tests_the_difference():
    result = check(gate(against="y", tolerance=0.03), 0.52, other=0.50)
    assert result.verdict == PASS and result.difference == pytest.approx(0.02)
    assert check(gate(against="y", tolerance=0.03), 0.54, other=0.50).verdict == FAIL
    assert result.allowed == "= y (0.5) ± 0.03"


@given(st.floats(-1e6, 1e6), st.floats(1e-3, 1e3), st.floats(-2, 2))
def test_a_value_farther_from_the_reference_is_never_graded_better(reference, tolerance, fraction):
    near = check(gate(reference=reference, tolerance=tolerance), reference + fraction * tolerance)
    far = check(gate(reference=reference, tolerance=tolerance), reference + 1.5 * fraction * tolerance)
    order = [PASS, MARGINAL, FAIL]
    assert order.index(far.verdict) >= order.index(near.verdict)


def test_per_run_checks_every_selected_row_and_names_its_inputs():
    table = pd.DataFrame({"delay": [10.0, 14.0, 20.0] * 2, "compensation": ["none"] * 3 + ["improved_aic"] * 3,
                          "x": [14.0, 18.0, 24.0, 0.5, 0.6, 2.7]})
    result = evaluate("sweep", gate(where={"compensation": "none"}, reference=18.0, tolerance=1.0), table, ["delay", "compensation"])
    assert [c.condition for c in result.checks] == ["delay 10", "delay 14", "delay 20"]
    assert [c.verdict for c in result.checks] == [FAIL, PASS, FAIL]
    assert result.verdict == FAIL and result.worst.condition == "delay 20"  # 6 off, the farthest outside


def test_per_group_averages_replicates_but_never_a_varied_input():
    table = pd.DataFrame({"mass_kg": [60.0, 60.0, 15.0, 15.0], "replicate": [0, 1, 0, 1], "x": [0.24, 0.26, 0.30, 0.36],
                          "predicted": [0.25, 0.25, 0.30, 0.30]})
    result = evaluate("free", gate(against="predicted", tolerance=0.03, per="group"), table, ["mass_kg"])
    assert [(c.condition, round(c.value, 6)) for c in result.checks] == [("mass_kg 60", 0.25), ("mass_kg 15", 0.33)]
    assert [c.verdict for c in result.checks] == [PASS, MARGINAL]  # 0.03 off: inside, at the edge


def test_nothing_to_test_fails_and_says_why():
    table = pd.DataFrame({"x": [1.0], "compensation": ["none"]})
    missing = evaluate("s", gate(metric="nope", at_most=1.0), table, [])
    assert missing.verdict == FAIL and missing.problem == "the table has no column nope"
    nothing = evaluate("s", gate(where={"compensation": "improved_aic"}, at_most=1.0), table, [])
    assert nothing.verdict == FAIL and "no row" in nothing.problem
