"""Normaliser: fit on training data, round trips, persistence and errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from myocollab.signals.normalize import Normaliser


def test_fit_transform_hand_computed() -> None:
    x = np.array([[1.0, 10.0], [3.0, 10.0]])
    nz = Normaliser().fit(x)
    np.testing.assert_allclose(nz.mean_, [2.0, 10.0])
    np.testing.assert_allclose(nz.scale_, [1.0, 1.0])  # std of [1,3] is 1; channel 2 constant -> 1
    assert nz.constant_channels_ == (1,)
    np.testing.assert_allclose(nz.transform(x), [[-1.0, 0.0], [1.0, 0.0]])
    np.testing.assert_allclose(nz.transform(np.array([5.0, 12.0])), [3.0, 2.0])


def test_round_trip_and_json() -> None:
    rng = np.random.default_rng(0)
    train = rng.normal(3.0, 2.0, size=(500, 6))
    test = rng.normal(3.0, 2.0, size=(50, 6))
    nz = Normaliser().fit(train)
    z = nz.transform(train)
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(z.std(axis=0), 1.0, atol=1e-12)
    np.testing.assert_allclose(nz.inverse_transform(nz.transform(test)), test, rtol=1e-12)
    again = Normaliser.from_dict(json.loads(json.dumps(nz.to_dict())))
    np.testing.assert_array_equal(again.transform(test), nz.transform(test))
    assert again.n_channels_ == 6 and again.n_samples_seen_ == 500


def test_fit_returns_self_and_uses_only_given_data() -> None:
    nz = Normaliser()
    assert nz.fit(np.ones((3, 2)) * [1.0, 2.0]) is nz
    assert nz.fit_transform(np.array([[0.0], [2.0]])).tolist() == [[-1.0], [1.0]]


def test_errors() -> None:
    nz = Normaliser()
    with pytest.raises(RuntimeError, match="not fitted"):
        nz.transform(np.zeros((2, 2)))
    with pytest.raises(RuntimeError, match="not fitted"):
        nz.to_dict()
    with pytest.raises(ValueError, match="shape"):
        nz.fit(np.zeros(5))
    with pytest.raises(ValueError, match="at least one sample"):
        nz.fit(np.zeros((0, 3)))
    bad = np.ones((4, 2))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="row 2, channel 1"):
        nz.fit(bad)
    nz.fit(np.random.default_rng(1).standard_normal((10, 6)))
    with pytest.raises(ValueError, match="fitted on 6 channels, got data with 8 channels"):
        nz.transform(np.zeros((3, 8)))
    with pytest.raises(ValueError, match="fitted on 6 channels"):
        nz.inverse_transform(np.zeros(5))
    d = nz.to_dict()
    with pytest.raises(ValueError, match="format"):
        Normaliser.from_dict({**d, "format": "other"})
    with pytest.raises(ValueError, match="missing field 'scale'"):
        Normaliser.from_dict({k: v for k, v in d.items() if k != "scale"})
    with pytest.raises(ValueError, match="6 values"):
        Normaliser.from_dict({**d, "mean": [0.0] * 5})
    with pytest.raises(ValueError, match="> 0"):
        Normaliser.from_dict({**d, "scale": [0.0] * 6})
