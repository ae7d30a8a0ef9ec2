"""Eq. 1-2 features, denoiser, decimation: hand-computed cases and streaming == batch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.config import FeatureConfig
from myocollab.signals.features import (
    Denoiser,
    StreamingDecimator,
    StreamingFeatures,
    alias_gain,
    decimate,
    extract_decimated,
    extract_features,
    lowpass,
    lowpass_gain,
    moving_rms,
)


# ----------------------------------------------------------------------------- Eq. 1
def test_moving_rms_hand_computed() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0])
    # N = 2, zero-padded history: i=0 uses only x[0] but still divides by 2
    expected = np.sqrt([1 / 2, (1 + 4) / 2, (4 + 9) / 2, (9 + 16) / 2])
    np.testing.assert_allclose(moving_rms(x, 2)[:, 0], expected, rtol=1e-15)


def test_moving_rms_window_one_is_abs_and_multichannel() -> None:
    x = np.array([[1.0, -2.0], [-3.0, 0.5]])
    np.testing.assert_allclose(moving_rms(x, 1), np.abs(x), rtol=1e-15)


@pytest.mark.parametrize("rows", [40000, 3072 + 5, 2048 + 100, 1025])
@pytest.mark.parametrize("n", [64, 5, 1500])
def test_moving_rms_matches_naive_definition_across_blocks(rows: int, n: int) -> None:
    rng = np.random.default_rng(3)
    # longer than one block (1024 rows) so the block-border correction is exercised, with a
    # last block shorter and longer than the window
    x = rng.standard_normal((rows, 2)) * np.array([1.0, 1e-3])
    got = moving_rms(x, n)
    padded = np.concatenate([np.zeros((n - 1, 2)), x**2])
    ref = np.sqrt(np.lib.stride_tricks.sliding_window_view(padded, n, axis=0).sum(axis=-1) / n)
    np.testing.assert_allclose(got, ref, rtol=1e-11)


def test_moving_rms_precise_in_quiet_part_after_loud_part() -> None:
    # a plain global cumsum loses ~1e-6 relative precision here; the blocked sum does not
    x = np.concatenate([np.full(200000, 100.0), np.full(1000, 1e-3)])[:, None]
    got = moving_rms(x, 64)[-1, 0]
    assert got == pytest.approx(1e-3, rel=1e-9)


def test_moving_rms_errors() -> None:
    with pytest.raises(ValueError, match="window"):
        moving_rms(np.zeros((4, 1)), 0)
    with pytest.raises(ValueError, match="shape"):
        moving_rms(np.zeros((2, 2, 2)), 3)
    assert moving_rms(np.zeros((0, 3)), 4).shape == (0, 3)


# ----------------------------------------------------------------------------- Eq. 2
def test_lowpass_hand_computed() -> None:
    x = np.ones(3)
    np.testing.assert_allclose(lowpass(x, 0.5)[:, 0], [0.5, 0.75, 0.875], rtol=1e-15)
    np.testing.assert_allclose(lowpass(x, 0.5, y0=2.0)[:, 0], [1.5, 1.25, 1.125], rtol=1e-15)
    np.testing.assert_allclose(lowpass(x, 1.0)[:, 0], x)


def test_lowpass_per_channel_initial_state() -> None:
    x = np.zeros((2, 2))
    y = lowpass(x, 0.25, y0=np.array([4.0, -8.0]))
    np.testing.assert_allclose(y, [[3.0, -6.0], [2.25, -4.5]])


def test_lowpass_errors() -> None:
    for z in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match="zeta"):
            lowpass(np.ones(3), z)


def test_lowpass_gain_and_alias_claim() -> None:
    # DC gain 1; -3 dB near zeta*fs/(2 pi) = 1.0 Hz for the paper's zeta at 1 kHz
    assert float(lowpass_gain(0.00628, 0.0, 1000.0)) == pytest.approx(1.0)
    assert float(lowpass_gain(0.00628, 1.0, 1000.0)) == pytest.approx(2**-0.5, rel=0.01)
    # decimating 1 kHz -> 100 Hz without an extra filter: at most 2 % survives above 50 Hz
    g = alias_gain(FeatureConfig(), 1000.0)
    w = 2 * np.pi * 50 / 1000
    hand = 0.00628 / abs(1 - (1 - 0.00628) * np.exp(-1j * w))
    assert g == pytest.approx(hand, rel=1e-9)
    assert g < 0.021


def test_alias_measured_on_decimated_tone() -> None:
    # a 400 Hz amplitude modulation of the RMS (aliases to 0 Hz at 100 Hz) is suppressed
    fs, n = 1000.0, 20000
    t = np.arange(n) / fs
    rms_like = 1.0 + 0.5 * np.sin(2 * np.pi * 400 * t)
    y = decimate(lowpass(rms_like, 0.00628), 10)[-500:, 0]
    assert np.ptp(y) < 0.01 * 0.5 * 2


# ----------------------------------------------------------------------------- denoiser
def _tone(f: float, fs: float, n: int) -> np.ndarray:
    return np.sin(2 * np.pi * f * np.arange(n) / fs)[:, None]


def test_denoiser_removes_mains_hum() -> None:
    fs = 1000.0
    den = Denoiser(fs, notch_hz=(50.0, 60.0))
    for f0 in (50.0, 60.0):
        y = den.apply(_tone(f0, fs, 10000))[3000:]
        atten_db = 20 * np.log10(np.sqrt(np.mean(y**2)) / np.sqrt(0.5))
        assert atten_db < -40.0, (f0, atten_db)
    y = den.apply(_tone(150.0, fs, 10000))[3000:]
    passband_db = 20 * np.log10(np.sqrt(np.mean(y**2)) / np.sqrt(0.5))
    assert abs(passband_db) < 0.5
    assert den.active and den.bandpass_hz_ == (20.0, 450.0) and den.notes == []


def test_denoiser_dc_offset_has_no_start_transient() -> None:
    x = np.full((500, 2), 3.0)
    np.testing.assert_allclose(Denoiser(1000.0).apply(x), 0.0, atol=1e-9)


def test_denoiser_low_rate_clips_and_disables() -> None:
    myo = Denoiser(200.0)  # Myo armband: Nyquist 100 Hz, 450 Hz corner impossible
    assert myo.highpass_only_ and myo.bandpass_hz_ == (20.0, 100.0)
    assert myo.notch_hz_ == (50.0,) and any("dropped" in n for n in myo.notes)
    y = myo.apply(_tone(50.0, 200.0, 4000))[1000:]
    assert np.sqrt(np.mean(y**2)) < 0.01
    slow = Denoiser(30.0)  # nothing fits below 0.95 x Nyquist = 14.25 Hz
    assert not slow.active and len(slow.notes) == 2
    x = np.random.default_rng(0).standard_normal((10, 2))
    np.testing.assert_array_equal(slow.apply(x), x)
    np.testing.assert_array_equal(slow.process(x), x)


def test_denoiser_errors() -> None:
    with pytest.raises(ValueError, match="fs_hz"):
        Denoiser(0.0)
    with pytest.raises(ValueError, match="bandpass_hz"):
        Denoiser(1000.0, bandpass_hz=(100.0, 50.0))
    with pytest.raises(ValueError, match="order"):
        Denoiser(1000.0, order=0)
    d = Denoiser(1000.0)
    d.process(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="channels"):
        d.process(np.zeros((3, 4)))


# ----------------------------------------------------------------------------- streaming
def _stream(sf: StreamingFeatures, x: np.ndarray, sizes: list[int]) -> np.ndarray:
    out, i, k = [], 0, 0
    while i < x.shape[0]:
        m = sizes[k % len(sizes)]
        k += 1
        out.append(sf.process(x[i : i + m]))
        i += m
    return np.concatenate(out, axis=0)


@settings(max_examples=40, deadline=None)
@given(
    sizes=st.lists(st.integers(0, 97), min_size=1, max_size=12).filter(lambda s: sum(s) > 0),
    denoise=st.booleans(),
    window=st.sampled_from([1, 2, 7, 64]),
    seed=st.integers(0, 2**16),
)
def test_streaming_equals_batch(sizes: list[int], denoise: bool, window: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((600, 3)) + 0.2
    cfg = FeatureConfig(rms_window=window, denoise=denoise, notch_hz=(50.0, 60.0))
    # the reference: the whole-array stage functions, composed (independent of the streaming code)
    stages = Denoiser.from_config(cfg, 1000.0).apply(x) if denoise else x
    batch = lowpass(moving_rms(stages, window), cfg.lpf_zeta)
    np.testing.assert_allclose(extract_features(x, 1000.0, cfg), batch, rtol=1e-9, atol=1e-12)
    sf = StreamingFeatures(cfg, 3, 1000.0)
    np.testing.assert_allclose(_stream(sf, x, sizes), batch, rtol=1e-9, atol=1e-12)
    sf.reset()  # reset reproduces the same stream
    np.testing.assert_allclose(_stream(sf, x, [1]), batch, rtol=1e-9, atol=1e-12)


def test_streaming_empty_and_errors() -> None:
    sf = StreamingFeatures(FeatureConfig(), 2, 1000.0)
    assert sf.process(np.zeros((0, 2))).shape == (0, 2)
    with pytest.raises(ValueError, match="shape"):
        sf.process(np.zeros((5, 3)))
    good = sf.process(np.ones((5, 2)))
    bad = np.ones((5, 2))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        sf.process(bad)
    # the bad chunk was discarded: the stream continues as if it never came
    ref = StreamingFeatures(FeatureConfig(), 2, 1000.0)
    ref.process(np.ones((5, 2)))
    np.testing.assert_array_equal(sf.process(np.ones((4, 2))), ref.process(np.ones((4, 2))))
    assert np.all(np.isfinite(good))
    with pytest.raises(ValueError, match="n_channels"):
        StreamingFeatures(FeatureConfig(), 0, 1000.0)


def test_extract_features_rejects_nan_and_uses_config() -> None:
    x = np.ones((100, 2))
    x[40, 1] = np.inf
    with pytest.raises(ValueError, match="row 40, channel 1"):
        extract_features(x, 1000.0)
    y = extract_features(np.ones((5, 1)), 1000.0, FeatureConfig(rms_window=1, lpf_zeta=1.0, denoise=False))
    np.testing.assert_allclose(y, 1.0)


# ----------------------------------------------------------------------------- decimation
def test_decimate_keeps_last_of_each_block() -> None:
    x = np.arange(23)
    np.testing.assert_array_equal(decimate(x, 10), [9, 19])
    np.testing.assert_array_equal(decimate(x, 1), x)
    with pytest.raises(ValueError, match="factor"):
        decimate(x, 0)


@settings(max_examples=40, deadline=None)
@given(sizes=st.lists(st.integers(0, 25), min_size=1, max_size=8).filter(lambda s: sum(s) > 0),
       factor=st.integers(1, 12))
def test_streaming_decimator_equals_batch(sizes: list[int], factor: int) -> None:
    x = np.arange(300 * 2).reshape(300, 2)
    dec = StreamingDecimator(factor)
    out, i, k = [], 0, 0
    while i < x.shape[0]:
        m = sizes[k % len(sizes)]
        k += 1
        out.append(dec.process(x[i : i + m]))
        i += m
    np.testing.assert_array_equal(np.concatenate(out), decimate(x, factor))
    dec.reset()
    np.testing.assert_array_equal(dec.process(x), decimate(x, factor))
    # start()/advance(): the rows a compiled caller selects itself (the streaming force kernel)
    dec.reset()
    out, i, k = [], 0, 0
    while i < x.shape[0]:
        m = sizes[k % len(sizes)]
        k += 1
        chunk = x[i : i + m]
        out.append(chunk[dec.start() :: factor])
        dec.advance(chunk.shape[0])
        i += m
    np.testing.assert_array_equal(np.concatenate(out), decimate(x, factor))


def test_extract_decimated_rate_check() -> None:
    x = np.random.default_rng(1).standard_normal((1000, 2))
    cfg = FeatureConfig()
    y = extract_decimated(x, 1000.0, cfg)
    assert y.shape == (100, 2)
    np.testing.assert_array_equal(y, extract_features(x, 1000.0, cfg)[9::10])
    with pytest.raises(ValueError, match="whole multiple"):
        extract_decimated(x, 1234.0, cfg)
    with pytest.raises(ValueError, match="decimation factor"):
        StreamingDecimator(0)


def test_moving_rms_exact_zero_after_loud_part_never_negative() -> None:
    x = np.concatenate([np.full(3000, 100.0) * np.sin(np.arange(3000)), np.zeros(200)])[:, None]
    y = moving_rms(x, 64)
    assert y[-1, 0] == 0.0 and np.all(y >= 0) and np.all(np.isfinite(y))
    sf = StreamingFeatures(FeatureConfig(denoise=False, lpf_zeta=1.0), 1, 1000.0)
    np.testing.assert_array_equal(np.concatenate([sf.process(x[:3100]), sf.process(x[3100:])])[-1], [0.0])


def test_decimation_without_antialias_filter_is_safe_on_emg_like_signal() -> None:
    """The claim behind :func:`decimate`: Eq. 1-2 leave ~nothing above the 50 Hz model Nyquist."""
    from scipy import signal

    rng = np.random.default_rng(0)
    fs, n = 1000.0, 60000
    t = np.arange(n) / fs
    env = 0.05 + 0.3 * np.clip(np.sin(2 * np.pi * 0.4 * t[:, None] + np.arange(3)), 0, None)
    feats = extract_features(env * rng.standard_normal((n, 3)), fs, FeatureConfig())
    f, p = signal.welch(feats[2000:], fs=fs, nperseg=4096, axis=0)
    frac = p[f >= 50.0].sum(axis=0) / p[f > 0].sum(axis=0)
    assert np.all(frac < 1e-5), frac  # measured ~1e-7 (-69 dB)
    ref = signal.filtfilt(signal.firwin(401, 40.0, fs=fs), [1.0], feats, axis=0)[9::10]
    ours = decimate(feats, 10)
    rel = np.sqrt(np.mean((ours - ref)[200:-50] ** 2, axis=0)) / np.std(ref[200:-50], axis=0)
    assert np.all(rel < 0.005), rel  # measured ~6e-4


@pytest.mark.parametrize("sizes", [[3000, 7, 1500], [1, 2999, 1500]])
def test_streaming_long_chunks_and_quiet_after_loud(sizes: list[int]) -> None:
    # long chunks take the blocked path; a 1e5 amplitude drop tests the round-off handling
    rng = np.random.default_rng(5)
    x = rng.standard_normal((4500, 2))
    x[:2000] *= 100.0
    x[2000:] *= 1e-3
    cfg = FeatureConfig(denoise=False)
    sf = StreamingFeatures(cfg, 2, 1000.0)
    ref = lowpass(moving_rms(x, cfg.rms_window), cfg.lpf_zeta)
    np.testing.assert_allclose(_stream(sf, x, sizes), ref, rtol=1e-9, atol=0.0)


@pytest.mark.parametrize("denoise", [False, True])
def test_extract_features_is_the_composition_of_the_stages(denoise: bool) -> None:
    # extract_features runs in cache-sized blocks; it must equal the stages applied in turn
    rng = np.random.default_rng(11)
    x = rng.standard_normal((70000, 3)) * np.array([1.0, 0.01, 30.0]) + 0.3
    cfg = FeatureConfig(denoise=denoise)
    stages = Denoiser.from_config(cfg, 1000.0).apply(x) if denoise else x
    ref = lowpass(moving_rms(stages, cfg.rms_window), cfg.lpf_zeta)
    np.testing.assert_allclose(extract_features(x, 1000.0, cfg), ref, rtol=1e-11, atol=0.0)


@settings(max_examples=30, deadline=None)
@given(
    sizes=st.lists(st.integers(0, 300), min_size=1, max_size=10).filter(lambda s: sum(s) > 0),
    denoise=st.booleans(),
    window=st.sampled_from([1, 3, 64, 200]),
    channels=st.integers(1, 7),
    seed=st.integers(0, 2**16),
)
def test_streaming_is_bit_identical_to_batch_for_any_chunking(
    sizes: list[int], denoise: bool, window: int, channels: int, seed: int
) -> None:
    """The fused kernel's window-sum recomputation sits at fixed stream positions: chunking changes nothing."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((900, channels)) * 10.0 ** rng.uniform(-3, 3, channels)
    cfg = FeatureConfig(rms_window=window, denoise=denoise)
    batch = extract_features(x, 1000.0, cfg)
    np.testing.assert_array_equal(_stream(StreamingFeatures(cfg, channels, 1000.0), x, sizes), batch)


def test_features_stay_precise_over_a_long_session() -> None:
    """10 min at 1 kHz, loud and quiet stretches: the compensated, periodically recomputed window
    sums keep the relative error at round-off level (vs the blocked reference sums)."""
    rng = np.random.default_rng(2)
    n = 600_000
    gain = np.where((np.arange(n) // 50_000) % 2 == 0, 300.0, 1e-3)[:, None]
    x = rng.standard_normal((n, 2)) * gain
    cfg = FeatureConfig(denoise=False, lpf_zeta=1.0)  # zeta = 1: the output is the RMS itself
    ref = moving_rms(x, cfg.rms_window)
    got = extract_features(x, 1000.0, cfg)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=0.0)
