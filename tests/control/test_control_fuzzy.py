"""Fuzzy sub-motion inference: Table 1 cell by cell, Eq. 22 memberships by hand, Eq. 23 sums."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.control.fuzzy import (
    LEVELS,
    RULE_TABLE,
    FuzzySubMotionClassifier,
    SubMotion,
    classify_sub_motion,
    level_point,
    memberships,
    sub_motion_scores,
)

A, R, D, F = "Accel", "RT", "Decel", "FA"
#: Table 1 retyped from the paper (rows: force-change level, columns: force level), independently of the module.
PAPER_TABLE = {
    "PH": [A, A, A, D, D, D],
    "PM": [R, A, A, D, D, R],
    "PS": [R, R, F, F, R, R],
    "NS": [R, R, F, F, R, R],
    "NM": [R, D, D, A, A, R],
    "NH": [D, D, D, A, A, A],
}
NAME = {"Accel": SubMotion.ACCEL, "RT": SubMotion.RT, "Decel": SubMotion.DECEL, "FA": SubMotion.FA}


def test_rule_table_is_the_paper_table() -> None:
    for i, row in enumerate(LEVELS):
        assert [SubMotion(int(c)) for c in RULE_TABLE[i]] == [NAME[n] for n in PAPER_TABLE[row]]
    with pytest.raises(ValueError):
        RULE_TABLE[0, 0] = 3  # written once, read-only


@pytest.mark.parametrize("change_level", LEVELS)
@pytest.mark.parametrize("force_level", LEVELS)
def test_each_cell_classifies_as_table_1(force_level: str, change_level: str) -> None:
    fmax, dfmax = 12.0, 1.5
    f = level_point(force_level, fmax)
    df = level_point(change_level, dfmax)
    got = classify_sub_motion(np.array([f]), np.array([df]), fmax, dfmax)[0]
    col = LEVELS.index(force_level)
    assert SubMotion(int(got)) == NAME[PAPER_TABLE[change_level][col]]


def test_memberships_by_hand() -> None:
    # b = 10, a = 5
    x = np.array([0.0, 2.5, 5.0, 7.5, 10.0, 12.0, -3.0, -8.0, -20.0])
    m = memberships(x, 10.0)
    #                 PH    PM   PS   NS   NM   NH
    expected = np.array(
        [
            [0.0, 0.0, 1.0, 1.0, 0.0, 0.0],  # 0: both small sets are 1
            [0.0, 0.5, 0.5, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
            [0.5, 0.5, 0.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # shoulder beyond b
            [0.0, 0.0, 0.0, 0.4, 0.6, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.4, 0.6],
            [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        ]
    )
    np.testing.assert_allclose(m, expected, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.floats(-100, 100, allow_nan=False), st.floats(0.1, 50))
def test_each_side_is_a_partition_of_unity(x: float, b: float) -> None:
    m = memberships(np.array([x]), b)[0]
    assert np.all(m >= 0) and np.all(m <= 1)
    pos, neg = m[:3].sum(), m[3:].sum()
    if x > 0:
        assert pos == pytest.approx(1.0) and neg == 0
    elif x < 0:
        assert neg == pytest.approx(1.0) and pos == 0


def test_scores_are_products_summed_over_the_table() -> None:
    # F = 2.5 (PS .5, PM .5), dF = 0.25 with max 1 (PS .5, PM .5):
    # (row PS, col PS)=FA .25, (PS, PM)=RT .25, (PM, PS)=Accel .25, (PM, PM)=Accel .25
    z = sub_motion_scores(np.array([2.5]), np.array([0.25]), 10.0, 1.0)[0]
    np.testing.assert_allclose(z, [0.5, 0.25, 0.0, 0.25])
    assert classify_sub_motion(np.array([2.5]), np.array([0.25]), 10.0, 1.0)[0] == SubMotion.ACCEL
    # product memberships of one side sum to 1 over all cells
    rng = np.random.default_rng(0)
    zs = sub_motion_scores(rng.normal(0, 8, 50), rng.normal(0, 1, 50), 10.0, 1.0)
    np.testing.assert_allclose(zs.sum(axis=1), 1.0)


def test_zero_force_ties_go_to_accel_and_nonfinite_to_fa() -> None:
    # F = 0: PS and NS both 1; with dF = PH: Accel (col PS) and Decel (col NS) tie -> Accel first.
    got = classify_sub_motion(np.array([0.0, np.nan]), np.array([1.0, 0.0]), 10.0, 1.0)
    assert list(got) == [SubMotion.ACCEL, SubMotion.FA]


def test_classifier_validation_and_from_forces() -> None:
    with pytest.raises(ValueError, match="force_max_n"):
        FuzzySubMotionClassifier(0.0, 1.0)
    with pytest.raises(ValueError, match="dforce_max_n"):
        FuzzySubMotionClassifier(1.0, float("nan"))
    with pytest.raises(ValueError, match="max_value"):
        memberships(np.array([1.0]), -1.0)
    with pytest.raises(ValueError, match="same length"):
        sub_motion_scores(np.zeros(2), np.zeros(3), 1.0, 1.0)
    c = FuzzySubMotionClassifier.from_forces(np.linspace(-10, 10, 201), np.linspace(-1, 1, 201), quantile=1.0)
    assert c.force_max_n == pytest.approx(10.0) and c.dforce_max_n == pytest.approx(1.0)
    with pytest.raises(ValueError, match="no interaction"):
        FuzzySubMotionClassifier.from_forces(np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match="level"):
        level_point("XX", 1.0)


# ----------------------------------------------------------------------------- compiled classifier
def _classify_by_definition(f: np.ndarray, df: np.ndarray, fmax: float, dfmax: float) -> np.ndarray:
    """Eq. 23 as written: argmax of the numpy scores, FA where every score is zero."""
    z = sub_motion_scores(f, df, fmax, dfmax)
    out = np.argmax(z, axis=1)
    out[z.sum(axis=1) <= 0.0] = SubMotion.FA
    return out


_EDGE = [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -5e-324, 1e-300, 1.7e308, -1.7e308]


@pytest.mark.filterwarnings("ignore:overflow")
def test_compiled_classifier_equals_the_definition_on_random_and_edge_inputs() -> None:
    rng = np.random.default_rng(3)
    for fmax, dfmax in ((12.0, 1.5), (1e-3, 1e3), (0.7, 0.01)):
        edge = np.array(_EDGE + [fmax, -fmax, fmax / 2, -fmax / 2, dfmax, -dfmax, dfmax / 2, -dfmax / 2])
        g1, g2 = np.meshgrid(edge, edge)
        q = rng.integers(-8, 9, size=20000) / 4.0  # exact level points, corners and boundaries
        f = np.concatenate([rng.normal(size=20000) * fmax, g1.ravel(), q * fmax, rng.normal(size=2000) * 1e-200])
        df = np.concatenate([rng.normal(size=20000) * dfmax, g2.ravel(), rng.permutation(q) * dfmax, rng.normal(size=2000)])
        np.testing.assert_array_equal(classify_sub_motion(f, df, fmax, dfmax), _classify_by_definition(f, df, fmax, dfmax))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(_EDGE)), min_size=3, max_size=3),
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(_EDGE)), min_size=3, max_size=3),
    st.floats(1e-3, 1e3),
    st.floats(1e-3, 1e3),
)
def test_compiled_classify_into_equals_the_definition(f: list[float], df: list[float], fmax: float, dfmax: float) -> None:
    fa, dfa = np.array(f), np.array(df)
    c = FuzzySubMotionClassifier(fmax, dfmax)
    out = np.full(3, -7, dtype=np.int64)
    with np.errstate(all="ignore"):
        expected = _classify_by_definition(fa, dfa, fmax, dfmax)
    assert c.classify_into(fa, dfa, out) is out
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(c.classify(fa, dfa), expected)
