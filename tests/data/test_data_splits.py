"""chronological_split: consecutive blocks, gap samples dropped at each boundary."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from myocollab.data.splits import chronological_split


def test_hand_case() -> None:
    tr, va, te = chronological_split(100, (0.7, 0.15, 0.15), gap=0)
    assert (tr, va, te) == (slice(0, 70), slice(70, 85), slice(85, 100))
    tr, va, te = chronological_split(100, (0.7, 0.15, 0.15), gap=5)
    assert (tr, va, te) == (slice(0, 70), slice(75, 85), slice(90, 100))


def test_zero_fractions() -> None:
    tr, va, te = chronological_split(50, (0.8, 0.0, 0.2), gap=3)
    assert (tr, va, te) == (slice(0, 40), slice(40, 40), slice(43, 50))
    tr, va, te = chronological_split(50, (1.0, 0.0, 0.0), gap=3)
    assert (tr, va, te) == (slice(0, 50), slice(50, 50), slice(50, 50))


@given(n=st.integers(200, 10_000), gap=st.integers(0, 10), f_tr=st.floats(0.3, 0.8))
def test_properties(n: int, gap: int, f_tr: float) -> None:
    f_va = (1 - f_tr) / 2
    tr, va, te = chronological_split(n, (f_tr, f_va, 1 - f_tr - f_va), gap=gap)
    assert tr.start == 0 and te.stop == n
    assert tr.stop <= va.start and va.stop <= te.start  # ordered, disjoint
    assert va.start - tr.stop == gap and te.start - va.stop == gap  # exactly `gap` dropped at each boundary
    # a window of gap + 1 samples never spans two splits
    used = set(range(tr.start, tr.stop)) | set(range(va.start, va.stop)) | set(range(te.start, te.stop))
    assert len(used) == n - 2 * gap


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((100, (0.5, 0.2, 0.2)), "sum to 1"),
        ((100, (0.7, 0.3)), "3 entries"),
        ((100, (0.0, 0.5, 0.5)), "train fraction"),
        ((100, (1.1, -0.05, -0.05)), ">= 0"),
        ((0, (0.7, 0.15, 0.15)), "positive integer"),
        ((10, (0.7, 0.15, 0.15), 5), "empty"),
        ((100, (0.7, 0.15, 0.15), -1), "non-negative"),
    ],
)
def test_errors(args: tuple, match: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValueError, match=match):
        chronological_split(*args)
