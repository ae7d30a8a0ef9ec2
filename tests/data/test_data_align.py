"""align_to_clock: linear when up-sampling, anti-aliased when down-sampling, strict edges."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.data.align import align_to_clock, overlap


def test_upsampling_is_linear_interpolation_hand_case() -> None:
    t_src = np.array([0.0, 0.01, 0.02])
    x_src = np.array([0.0, 10.0, 30.0])
    t_tgt = np.array([0.0, 0.0025, 0.005, 0.01, 0.015, 0.02])
    assert np.allclose(align_to_clock(t_src, x_src, t_tgt), [0.0, 2.5, 5.0, 10.0, 20.0, 30.0])


@settings(max_examples=40, deadline=None)
@given(
    fs_src=st.floats(50, 500), fs_tgt_ratio=st.floats(1.0, 8.0), offset=st.floats(0, 0.5),
    a=st.floats(-5, 5), b=st.floats(-100, 100),
)
def test_upsampling_a_linear_signal_is_exact(fs_src: float, fs_tgt_ratio: float, offset: float, a: float, b: float) -> None:
    t_src = np.arange(200) / fs_src
    t_tgt = offset / fs_src + np.arange(int(150 * fs_tgt_ratio)) / (fs_src * fs_tgt_ratio)
    t_tgt = t_tgt[t_tgt <= t_src[-1]]
    out = align_to_clock(t_src, np.stack([a * t_src + b, -t_src], 1), t_tgt)
    assert out.shape == (t_tgt.size, 2)
    assert np.allclose(out[:, 0], a * t_tgt + b, atol=1e-9 * (1 + abs(b)))
    assert np.allclose(out[:, 1], -t_tgt, atol=1e-12)


def test_same_clock_is_a_copy() -> None:
    t = np.arange(10) / 10.0
    x = np.random.default_rng(0).normal(size=(10, 2))
    out = align_to_clock(t, x, t)
    assert np.array_equal(out, x) and out is not x


def test_downsampling_removes_aliases_and_keeps_the_passband() -> None:
    fs_src, fs_tgt = 2000.0, 200.0
    t_src = np.arange(int(4 * fs_src)) / fs_src
    t_tgt = np.arange(int(4 * fs_tgt)) / fs_tgt
    slow = np.sin(2 * np.pi * 5.0 * t_src)  # well inside the new band
    fast = np.sin(2 * np.pi * 390.0 * t_src)  # would alias to 10 Hz at 200 Hz
    out_slow = align_to_clock(t_src, slow, t_tgt)
    out_fast = align_to_clock(t_src, fast, t_tgt)
    inner = slice(40, -40)
    assert np.allclose(out_slow[inner], np.sin(2 * np.pi * 5.0 * t_tgt)[inner], atol=2e-3)
    naive = np.interp(t_tgt, t_src, fast)
    assert np.std(naive[inner]) > 0.5  # plain decimation aliases the 390 Hz tone
    assert np.std(out_fast[inner]) < 1e-3  # the anti-alias filter removes it


def test_edges_hold_within_half_a_period_and_raise_beyond() -> None:
    t_src = np.arange(11) / 10.0
    x = np.arange(11.0)
    out = align_to_clock(t_src, x, np.array([-0.04, 0.0, 1.0, 1.04]))
    assert np.allclose(out, [0.0, 0.0, 10.0, 10.0])
    with pytest.raises(ValueError, match="outside the source"):
        align_to_clock(t_src, x, np.array([0.5, 1.2]))
    with pytest.raises(ValueError, match="outside the source"):
        align_to_clock(t_src, x, np.array([-0.06, 0.5]))
    assert overlap(t_src, t_src + 0.3) == pytest.approx((0.3, 1.0))
    with pytest.raises(ValueError, match="do not overlap"):
        overlap(t_src, t_src + 5.0)


def test_bad_inputs() -> None:
    t = np.arange(5) / 5.0
    with pytest.raises(ValueError, match="strictly increasing"):
        align_to_clock(np.array([0.0, 0.2, 0.1, 0.3]), np.zeros(4), t[:2])
    with pytest.raises(ValueError, match="NaN"):
        align_to_clock(t, np.array([0.0, np.nan, 0, 0, 0]), t)
    with pytest.raises(ValueError, match="shape"):
        align_to_clock(t, np.zeros(4), t)
