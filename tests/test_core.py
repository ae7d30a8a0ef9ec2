"""The shared core types: Recording and the cross-stage configs."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.config import FeatureConfig, SafetyLimits
from myocollab.data.recording import Recording


def test_recording_defaults_names_and_shapes() -> None:
    n = 10
    rec = Recording(t=np.arange(n) / 1000.0, emg=np.zeros((n, 6)), fs_hz=1000.0,
                    angles=np.zeros((n, 4)), force=np.zeros((n, 3)))
    assert rec.emg_names == ("emg1", "emg2", "emg3", "emg4", "emg5", "emg6")
    assert rec.angle_names == ("elbow", "shoulder_x", "shoulder_y", "shoulder_z")
    assert rec.force_names == ("fx", "fy", "fz")
    assert rec.duration_s == pytest.approx(0.01)
    assert rec.meta["warnings"] == []
    part = rec.slice(2, 5)
    assert part.n_samples == 3 and part.emg.shape == (3, 6)


def test_recording_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match="emg"):
        Recording(t=np.arange(5.0), emg=np.zeros((4, 2)), fs_hz=1.0)
    with pytest.raises(ValueError, match="force"):
        Recording(t=np.arange(5.0), emg=np.zeros((5, 2)), fs_hz=1.0, force=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="fs_hz"):
        Recording(t=np.arange(5.0), emg=np.zeros((5, 2)), fs_hz=0.0)


def test_feature_config_rates_must_nest() -> None:
    assert FeatureConfig().decimation(1000.0) == 10
    with pytest.raises(ValueError, match="whole multiple"):
        FeatureConfig().decimation(1024.0)
    with pytest.raises(ValueError, match="lpf_zeta"):
        FeatureConfig(lpf_zeta=0.0)


def test_safety_limits_refuse_nonsense() -> None:
    with pytest.raises(ValueError, match="v_max"):
        SafetyLimits(v_max_m_s=0.0)
    with pytest.raises(ValueError, match="f_stop"):
        SafetyLimits(f_stop_n=-1.0)


def test_sanitize_velocity_clamps_and_drops_nonfinite() -> None:
    from myocollab.safety import sanitize_velocity

    out = sanitize_velocity(np.array([0.05, -0.5, 0.01]))
    np.testing.assert_allclose(out.velocity_m_s, [0.02, -0.02, 0.01])
    assert out.clamped and not out.nonfinite
    for bad in (np.nan, np.inf, -np.inf):
        out = sanitize_velocity(np.array([0.01, bad, 0.0]))
        np.testing.assert_array_equal(out.velocity_m_s, np.zeros(3))
        assert out.nonfinite
    with pytest.raises(ValueError, match="shape"):
        sanitize_velocity(np.zeros(2))
