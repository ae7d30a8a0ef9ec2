"""Session re-reference (signals.rereference): the estimator on hand-computed cases, round trip, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from myocollab.signals.rereference import SessionReference, reference_window


def test_percentile_statistic_by_hand() -> None:
    # 90th percentile of 1..5 (linear interpolation): position 0.9 * 4 = 3.6 -> 4 + 0.6 * (5 - 4) = 4.6
    x = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0], [4.0, 40.0], [5.0, 50.0]])
    ref = SessionReference(percentile=90.0).fit(x)
    np.testing.assert_allclose(ref.reference_, [4.6, 46.0], rtol=0, atol=1e-12)
    # a new session: channel 0 x2, channel 1 x0.5 -> P90 9.2 and 23 -> gains 2 and 0.5
    new = x * np.array([2.0, 0.5])
    np.testing.assert_allclose(ref.gains(new), [2.0, 0.5], rtol=1e-14)
    np.testing.assert_allclose(ref.apply(new, ref.gains(new)), x, rtol=1e-14)


def test_known_gains_recovered_exactly_on_synthetic_amplitudes() -> None:
    rng = np.random.default_rng(3)
    calib = np.abs(rng.standard_normal((4000, 6))) * rng.uniform(0.2, 2.0, 6)
    true_gain = np.array([0.6, 1.6, 1.0, 0.83, 1.25, 0.71])
    ref = SessionReference().fit(calib)
    # the same activity, other electrodes: every channel scaled by its gain
    np.testing.assert_allclose(ref.gains(calib * true_gain), true_gain, rtol=1e-12)
    # the estimate reads only the window it is given: another activity gives another (non-exact) gain
    other = np.abs(rng.standard_normal((400, 6))) * rng.uniform(0.2, 2.0, 6)
    assert not np.allclose(ref.gains(other * true_gain), true_gain, rtol=1e-3)


def test_reference_window_mask() -> None:
    t = np.arange(0.0, 10.0, 0.01) + 5.0  # starts at 5 s
    m = reference_window(t, 2.0)
    assert m.sum() == 200 and m[:200].all() and not m[200:].any()


def test_round_trip_through_json() -> None:
    x = np.abs(np.random.default_rng(0).standard_normal((500, 3))) + 0.1
    ref = SessionReference(percentile=95.0).fit(x, ("a", "b", "c"))
    back = SessionReference.from_dict(json.loads(json.dumps(ref.to_dict())))
    np.testing.assert_array_equal(back.reference_, ref.reference_)
    assert (back.percentile, back.n_channels_, back.channel_names_, back.n_samples_seen_) == (95.0, 3, ("a", "b", "c"), 500)
    np.testing.assert_array_equal(back.gains(x * 2.0), ref.gains(x * 2.0))


def test_window_longer_than_the_recording_is_refused() -> None:
    t = np.arange(0.0, 3.0, 0.01)
    with pytest.raises(ValueError, match=r"reference_s = 5 s is not shorter than the rec\.npz"):
        reference_window(t, 5.0, "rec.npz")
    with pytest.raises(ValueError, match="reference_s must be"):
        reference_window(t, -1.0)


def test_zero_amplitude_channel_is_named() -> None:
    x = np.abs(np.random.default_rng(1).standard_normal((100, 3))) + 0.1
    ref = SessionReference().fit(x, ("biceps", "triceps", "deltoid"))
    dead = x.copy()
    dead[:, 1] = 0.0
    with pytest.raises(ValueError, match="new-session channel 'triceps' has zero amplitude"):
        ref.gains(dead)
    with pytest.raises(ValueError, match="calibration channel 'deltoid' has zero amplitude"):
        SessionReference().fit(np.column_stack([x[:, :2], np.zeros(100)]), ("biceps", "triceps", "deltoid"))


def test_channel_count_mismatch_names_the_field() -> None:
    ref = SessionReference().fit(np.ones((10, 3)))
    with pytest.raises(ValueError, match="n_channels - the calibration reference has 3 channels, .* 4"):
        ref.gains(np.ones((10, 4)))
    with pytest.raises(ValueError, match="n_channels"):
        ref.apply(np.ones((10, 3)), np.ones(2))


def test_from_dict_errors_name_the_field() -> None:
    good = SessionReference().fit(np.ones((10, 2))).to_dict()
    for key in ("percentile", "n_channels", "reference"):
        with pytest.raises(ValueError, match=f"missing field '{key}'"):
            SessionReference.from_dict({k: v for k, v in good.items() if k != key})
    with pytest.raises(ValueError, match="field 'format'"):
        SessionReference.from_dict({**good, "format": "x"})
    with pytest.raises(ValueError, match="field 'reference' must have n_channels = 3"):
        SessionReference.from_dict({**good, "n_channels": 3})
    with pytest.raises(ValueError, match="field 'reference' must be finite"):
        SessionReference.from_dict({**good, "reference": [1.0, 0.0]})
    with pytest.raises(ValueError, match="field 'percentile'"):
        SessionReference.from_dict({**good, "percentile": 0.0})
    with pytest.raises(RuntimeError, match="not fitted"):
        SessionReference().gains(np.ones((3, 2)))
