"""Baselines: ADC (Eq. 28) by hand and from demonstrations, GPRIL fit/predict, SB3 wrapper."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.control.baselines import (
    AdaptiveAdmittanceController,
    GPRILController,
    SB3Controller,
    sac_obs_scale,
)
from myocollab.control.demo_data import preset_maxima, resample_demos
from myocollab.control.fuzzy import FuzzySubMotionClassifier
from myocollab.interfaces import Controller
from myocollab.safety import sanitize_velocity


@dataclass
class FakeDemo:
    """Stand-in for myocollab.data.demos.Demonstration (t, force, velocity, meta)."""

    t: np.ndarray
    force: np.ndarray
    velocity: np.ndarray
    meta: dict = field(default_factory=dict)


def toy_demos(n: int = 3, seed: int = 0) -> list[FakeDemo]:
    """Follower speed grows with leader force and saturates at 0.02 m/s (100 Hz)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        t = np.arange(0, 10, 0.01)
        f = np.stack([12 * np.sin(2 * np.pi * t / 10 + rng.uniform(0, 6)) + rng.normal(0, 0.3, t.size) for _ in range(3)], 1)
        v = np.clip(0.0015 * f + 1e-5 * f * np.abs(f), -0.02, 0.02)
        out.append(FakeDemo(t, f, v))
    return out


def test_adc_equation_28_by_hand() -> None:
    adc = AdaptiveAdmittanceController(0.5, 1.5, 0.0, 10.0, cycle_s=0.05)
    assert isinstance(adc, Controller)
    kp, kd = adc.gains(np.array([5.0, -5.0, 0.0]))
    np.testing.assert_allclose(kp, [1.0, 1.0, 0.5])
    np.testing.assert_allclose(kd, 0.2 * np.sqrt([1.0, 1.0, 0.5]))
    # v = kp F + kd dF/dt [mm/s]: 1*5 + 0.2*(0.1/0.05) = 5.4 mm/s ; -5 + 0.2*(-0.1/0.05) = -5.4 ; 0.5*0 + 0.2*sqrt(.5)*0
    v = adc.act(np.array([5.0, -5.0, 0.0]), np.array([0.1, -0.1, 0.0]))
    np.testing.assert_allclose(v, [0.0054, -0.0054, 0.0])
    np.testing.assert_allclose(adc.act(np.array([30.0, -30.0, 0.0]), np.zeros(3)), [0.02, -0.02, 0.0])
    np.testing.assert_array_equal(adc.act(np.array([np.nan, 1.0, 1.0]), np.zeros(3)), np.zeros(3))
    with pytest.raises(ValueError, match="kp_min"):
        AdaptiveAdmittanceController(2.0, 1.0, 0.0, 10.0)
    with pytest.raises(ValueError, match="f_min"):
        AdaptiveAdmittanceController(1.0, 2.0, 10.0, 10.0)


def test_adc_constants_come_from_the_demonstrations() -> None:
    samples = resample_demos(toy_demos(), cycle_s=0.05)
    adc = AdaptiveAdmittanceController.from_demonstrations(samples)
    af = np.abs(samples.force_n)
    assert adc.f_min_n == pytest.approx(np.quantile(af, 0.05))
    assert adc.f_max_n == pytest.approx(np.quantile(af, 0.95))
    # demo ratio |v|/|F| = 1.5 mm/s/N + 0.01|F| ... grows with force
    assert 1.4 < adc.kp_min_mm_s_n < adc.kp_max_mm_s_n < 1.8


def test_resample_demos_validation() -> None:
    d = toy_demos(1)[0]
    s = resample_demos([d], cycle_s=0.05)
    assert s.force_n.shape == s.velocity_m_s.shape == s.dforce_n.shape
    np.testing.assert_allclose(s.force_n[1:5, 0], d.force[5:25:5, 0])
    np.testing.assert_allclose(s.dforce_n[1:], np.diff(s.force_n, axis=0)[: len(s.dforce_n) - 1] * (np.diff(s.demo_index) == 0)[:, None])
    with pytest.raises(ValueError, match="no demonstrations"):
        resample_demos([])
    with pytest.raises(ValueError, match="demonstration 1: field t"):
        resample_demos([d, FakeDemo(d.t[::-1], d.force, d.velocity)])
    with pytest.raises(ValueError, match="demonstration 0: force"):
        resample_demos([FakeDemo(d.t, d.force[:, :2], d.velocity)])
    fmax, dfmax = preset_maxima(s)
    assert fmax == pytest.approx(np.quantile(np.abs(s.force_n), 0.95))
    assert dfmax > 0


def test_gpril_reproduces_the_demo_mapping() -> None:
    samples = resample_demos(toy_demos(1), cycle_s=0.05)
    clf = FuzzySubMotionClassifier(*preset_maxima(samples))
    gp = GPRILController(max_samples_per_model=60, random_state=0).fit(samples, clf)
    assert isinstance(gp, Controller)
    f = np.array([-8.0, 3.0, 10.0])
    v = gp.act(f, np.zeros(3))
    np.testing.assert_allclose(v, np.clip(0.0015 * f + 1e-5 * f * np.abs(f), -0.02, 0.02), atol=2e-3)
    assert np.all(np.abs(gp.act(np.array([200.0, -200, 0]), np.zeros(3))) <= 0.02)
    np.testing.assert_array_equal(gp.act(np.array([np.inf, 0, 0]), np.zeros(3)), np.zeros(3))
    # deterministic given random_state
    gp2 = GPRILController(max_samples_per_model=60, random_state=0).fit(samples, clf)
    np.testing.assert_array_equal(gp2.act(f, np.zeros(3)), v)
    with pytest.raises(RuntimeError, match="not fitted"):
        GPRILController().predict(np.zeros(1), np.zeros(1))


def test_sb3_wrapper_scales_observations_and_clamps() -> None:
    class Model:
        def __init__(self) -> None:
            self.seen: list[np.ndarray] = []

        def predict(self, obs: np.ndarray, deterministic: bool = False) -> tuple[np.ndarray, None]:
            assert deterministic
            self.seen.append(obs)
            return np.array([0.5, -0.01, 0.0]), None

    m = Model()
    ctl = SB3Controller(m, sac_obs_scale(10.0, 1.0))
    v = ctl.act(np.array([10.0, 5.0, 0.0]), np.array([1.0, 0.5, 0.0]))
    np.testing.assert_allclose(m.seen[0], [1.0, 0.5, 0.0, 1.0, 0.5, 0.0])
    np.testing.assert_allclose(v, [0.02, -0.01, 0.0])
    np.testing.assert_array_equal(ctl.act(np.array([np.nan, 0, 0]), np.zeros(3)), np.zeros(3))
    with pytest.raises(ValueError):
        sac_obs_scale(0.0, 1.0)


# ----------------------------------------------------------------------------- compiled kernels
def _adc_by_definition(adc: AdaptiveAdmittanceController, f: np.ndarray, df: np.ndarray) -> np.ndarray:
    """Eq. 28 in numpy, as the controller computed it before the compiled kernel."""
    kp, kd = adc.gains(f)
    return (kp * f + kd * df / adc.cycle_s) / 1000.0


_EDGE = [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, 1e-300, 1.7e308, -1.7e308, 1.0, 15.0, -15.0]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(_EDGE)), min_size=3, max_size=3),
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(_EDGE)), min_size=3, max_size=3),
)
def test_adc_kernel_is_bit_identical_to_the_numpy_form(f: list[float], df: list[float]) -> None:
    adc = AdaptiveAdmittanceController(0.5, 2.0, 1.0, 15.0, 0.05)
    fa, dfa = np.array(f), np.array(df)
    with np.errstate(all="ignore"):
        expected = _adc_by_definition(adc, fa, dfa)
        got = adc.speed_m_s(fa, dfa)
        v = adc.act(fa, dfa)
    np.testing.assert_array_equal(got, expected)  # NaN in the same places, every other bit equal
    np.testing.assert_array_equal(v, sanitize_velocity(expected, adc.v_max_m_s).velocity_m_s)


def test_gpril_kernel_weight_product_equals_sklearn_predict() -> None:
    samples = resample_demos(toy_demos(2), cycle_s=0.05)
    clf = FuzzySubMotionClassifier(*preset_maxima(samples))
    gp = GPRILController(max_samples_per_model=80, min_samples_per_model=20, random_state=1).fit(samples, clf)
    rng = np.random.default_rng(5)
    fm, dfm = clf.force_max_n, clf.dforce_max_n
    q = rng.integers(-8, 9, size=400) / 4.0  # level points and boundaries of the fuzzy partition
    f = np.concatenate([rng.normal(size=3000) * fm, [0.0, -0.0, 1e-300, 1e6, -1e6], q * fm])
    df = np.concatenate([rng.normal(size=3000) * dfm, [-0.0, 0.0, -1e-300, 0.0, 1e6], rng.permutation(q) * dfm])
    ref = gp.predict_sklearn(f, df)
    np.testing.assert_allclose(gp.predict(f, df), ref, rtol=0, atol=1e-9)
    # the per-cycle path (3 axes) equals the clamped reference
    gp.warm_up()
    for i in range(0, 300, 3):
        v = gp.act(f[i : i + 3], df[i : i + 3])
        np.testing.assert_allclose(v, np.clip(ref[i : i + 3], -0.02, 0.02), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(gp.act(np.array([0.0, np.nan, 0.0]), np.zeros(3)), np.zeros(3))
    with pytest.raises(RuntimeError, match="not fitted"):
        GPRILController().act(np.zeros(3), np.zeros(3))
