"""8-channel forearm EMG -> 1-D grip force on a real Dutra recording (skips without ../shared/data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from myocollab.config import FeatureConfig
from myocollab.force import make_estimator
from myocollab.force.metrics import axis_metrics
from myocollab.force.streaming import StreamingForceEstimator


@pytest.mark.realdata
def test_dutra_grip_force_fos_and_aga_tgnn(shared_data: Path) -> None:
    from myocollab.data.realdata import load_dutra_mat

    path = shared_data / "dutra-myo-grasp-fsr" / "EMG_Data_and_Force_signals" / "EMG_force_datalog" / "recording_force_v7.mat"
    if not path.is_file():
        pytest.skip(f"{path} not available")
    rec = load_dutra_mat(path)
    n = rec.n_samples
    train, test = rec.slice(0, int(0.7 * n)), rec.slice(int(0.7 * n), n)
    cfg = FeatureConfig(rms_window=13, lpf_zeta=0.0314)
    fos = make_estimator("fos", feature_config=cfg).fit([train])
    pred = fos.predict(test)
    assert pred.force.shape[1] == 1 and fos.spec_.n_channels == 8 and fos.spec_.n_angles == 0
    assert test.force is not None
    r2 = axis_metrics(test.force[1::2], pred.force, fos.spec_.force_names)[fos.spec_.force_names[0]]["r2"]
    assert r2 > 0.5  # the grip force follows the forearm EMG envelope (SOURCE.md: ridge R^2 ~0.9)
    aga = make_estimator("aga-tgnn", feature_config=cfg, hidden_size=8, epochs=1).fit([train])
    s = StreamingForceEstimator(aga)
    np.testing.assert_allclose(s.update_all(test.emg, None), aga.predict(test).force, atol=1e-5)
