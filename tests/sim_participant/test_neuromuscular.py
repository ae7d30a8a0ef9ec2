"""Activation dynamics, the EMG-activation relation, noise banks and the EMG synthesiser."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.sim.participant.neuromuscular import (
    EmgSynth,
    NoiseBank,
    activation_response,
    emg_envelope,
    time_constants,
)


def _euler(a0, u_start, u_end, tau, n, ramp_n, dt, sub=1000):
    """Reference: fine explicit integration of da/dt = (u - a) / tau with the same ramp."""
    a = a0.copy()
    out = []
    h = dt / sub
    for k in range(n):
        for j in range(sub):
            t = k * dt + (j + 0.5) * h
            u = u_start + (u_end - u_start) * min(t / (ramp_n * dt), 1.0)
            a = a + h * (u - a) / tau
        out.append(a.copy())
    return np.array(out)


def test_activation_response_matches_numerical_integration() -> None:
    a0 = np.array([0.05, 0.5, 0.2])
    u0 = np.array([0.05, 0.4, 0.3])
    u1 = np.array([0.8, 0.1, 0.3])
    tau = np.array([0.015, 0.05, 0.03])
    for n, ramp in ((10, 10), (25, 10), (5, 10)):
        u, a = activation_response(a0, u0, u1, tau, n, ramp, 1e-3)
        np.testing.assert_allclose(a, _euler(a0, u0, u1, tau, n, ramp, 1e-3), atol=2e-5)
        assert u.shape == (n, 3)
        np.testing.assert_allclose(u[min(n, ramp) - 1], u0 + (u1 - u0) * min(n, ramp) / ramp)


def test_activation_lags_excitation_by_its_time_constant() -> None:
    a0 = np.zeros(1)
    tau = time_constants(np.ones(1), a0, 0.015, 0.05)
    assert tau[0] == pytest.approx(0.015 * 0.5)  # tau_act (0.5 + 1.5 a) at a = 0
    _, a = activation_response(a0, np.ones(1), np.ones(1), np.full(1, 0.02), 200, 1, 1e-3)
    k63 = int(np.argmax(a[:, 0] >= 1 - np.exp(-1)))
    assert k63 + 1 == pytest.approx(20, abs=1)  # 63 % after one time constant (20 ms)
    # Relaxation is slower than activation at the same level.
    t_up = time_constants(np.array([0.6]), np.array([0.5]), 0.015, 0.05)
    t_down = time_constants(np.array([0.4]), np.array([0.5]), 0.015, 0.05)
    assert t_down[0] > t_up[0]


def test_emg_envelope_is_monotone_convex_and_fixes_endpoints() -> None:
    u = np.linspace(0, 1, 101)[:, None]
    e = emg_envelope(u, np.array([-2.0]))[:, 0]
    assert e[0] == pytest.approx(0.0) and e[-1] == pytest.approx(1.0)
    assert np.all(np.diff(e) > 0) and np.all(np.diff(e, 2) > -1e-12)
    assert e[50] < 0.5
    # Hand-computed: A = -2, u = 0.5 -> log(1 + 0.5 (e^-2 - 1)) / -2.
    assert e[50] == pytest.approx(np.log(1 + 0.5 * (np.exp(-2) - 1)) / -2)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.integers(min_value=1, max_value=700), min_size=1, max_size=12))
def test_noise_bank_serves_the_same_samples_for_any_chunking(chunks: list[int]) -> None:
    from scipy import signal

    sos = signal.butter(2, [20, 350], btype="bandpass", fs=1000, output="sos")
    total = sum(chunks)

    def ramp(first: int, rows: int) -> np.ndarray:
        return np.arange(first, first + rows, dtype=float)[:, None]

    def bank() -> NoiseBank:
        return NoiseBank(np.random.default_rng(5), 4, np.arange(1, 5.0), sos, 2, block=300, walk=(2, 3), deterministic=ramp)

    ref = bank().take(total).copy()
    b = bank()
    got = np.concatenate([b.take(n).copy() for n in chunks])
    np.testing.assert_allclose(got, ref, atol=1e-12)
    # The walk column integrates white noise of SD 3; the last column is white (SD 4) plus the ramp.
    white = np.random.default_rng(5).standard_normal((max(total, 300), 4))[:total]
    np.testing.assert_allclose(ref[:, 2], np.cumsum(3.0 * white[:, 2]), atol=1e-9)
    np.testing.assert_allclose(ref[:, 3], 4.0 * white[:, 3] + np.arange(total), atol=1e-9)


def _synth(hum: float = 0.0, noise: float = 0.0, fs: float = 1000.0) -> EmgSynth:
    mixing = np.array([[0.5, 0.1], [0.0, 1.0]])
    return EmgSynth(
        fs, (20.0, 350.0), mixing, np.full(2, noise), np.full(2, hum), np.zeros((2, 2)), 50.0, np.random.default_rng(1)
    )


def test_emg_amplitude_follows_envelope_and_crosstalk() -> None:
    synth = _synth()
    env = np.zeros((20000, 2))
    env[:, 1] = 0.8
    emg = synth.synth(env)
    rms = np.sqrt(np.mean(emg**2, axis=0))
    # Channel 0 sees 10 % crosstalk of muscle 1, channel 1 sees all of it (gain 1 mV).
    assert rms[1] == pytest.approx(0.8, rel=0.05)
    assert rms[0] == pytest.approx(0.08, rel=0.08)
    spectrum = np.abs(np.fft.rfft(emg[:, 1])) ** 2
    freqs = np.fft.rfftfreq(emg.shape[0], 1e-3)
    in_band = spectrum[(freqs > 20) & (freqs < 350)].sum() / spectrum.sum()
    assert in_band > 0.8


def test_hum_appears_at_mains_frequency_and_electrode_noise_adds() -> None:
    synth = _synth(hum=0.01, noise=0.002)
    emg = synth.synth(np.zeros((4000, 2)))
    spectrum = np.abs(np.fft.rfft(emg[:, 0]))
    freqs = np.fft.rfftfreq(4000, 1e-3)
    assert freqs[int(np.argmax(spectrum))] == pytest.approx(50.0)
    assert spectrum[np.argmin(np.abs(freqs - 150))] > 5 * np.median(spectrum)
    resid = emg[:, 0] - 0.01 * (np.sin(2 * np.pi * 50 * np.arange(4000) / 1000) + 0.25 * np.sin(2 * np.pi * 150 * np.arange(4000) / 1000))
    assert np.std(resid) == pytest.approx(0.002, rel=0.1)
