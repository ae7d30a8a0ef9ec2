"""Session-shift augmentation of the neural models' training (random electrode gains, angle offsets)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from force_testdata import TINY, small_feature_config, synthetic_recording
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.io import write_recording
from myocollab.force import load_model, make_estimator
from myocollab.force.config import NetConfig, TrainingConfig
from myocollab.force.nets import build_net
from myocollab.force.training import Augmentation, Segment, train_net

FEAT = ["--rms-window", "16", "--lpf-zeta", "0.05", "--no-denoise"]


def test_gain_and_offset_act_on_the_raw_signals() -> None:
    """z' = normalise(g * raw) for the EMG and normalise(theta + d) for the angles, hand-computed."""
    rng = np.random.default_rng(0)
    b, t, c, d1, a = 3, 5, 4, 2, 2
    raw = rng.uniform(0.1, 2.0, (b, t, c, d1))
    theta = rng.uniform(-40, 90, (b, t, a))
    m, s = rng.uniform(0.2, 1.0, c), rng.uniform(0.1, 0.5, c)
    mu, sd = np.array([90.0, 20.0]), np.array([20.0, 8.0])
    z = (raw - m[None, None, :, None]) / s[None, None, :, None]
    za = (theta - mu) / sd
    aug = Augmentation(gain_sigma=0.3, angle_sd_deg=2.5, feature_mean_over_scale=tuple(m / s),
                       angle_scale_deg=tuple(sd), seed=7)
    lag_t, ang_t = torch.as_tensor(z), torch.as_tensor(za)
    out_l, out_a = aug.apply(lag_t, ang_t, torch.Generator().manual_seed(7))
    ref = torch.Generator().manual_seed(7)  # the documented draw order: gains (B, C), then offsets (B, A)
    g = np.exp(0.3 * torch.randn(b, c, generator=ref, dtype=torch.float64).numpy())
    off = 2.5 * torch.randn(b, a, generator=ref, dtype=torch.float64).numpy()
    want_l = (g[:, None, :, None] * raw - m[None, None, :, None]) / s[None, None, :, None]
    want_a = (theta + off[:, None, :] - mu) / sd
    np.testing.assert_allclose(out_l.numpy(), want_l, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out_a.numpy(), want_a, rtol=1e-12, atol=1e-12)
    # one draw per sequence and channel: constant over time and lags
    ratio = (out_l.numpy() * s[None, None, :, None] + m[None, None, :, None]) / raw
    assert np.allclose(ratio, ratio[:, :1, :, :1])
    assert np.array_equal(lag_t.numpy(), z)  # inputs untouched
    # another seed, other draws; the same seed, the same
    other, _ = aug.apply(lag_t, ang_t, torch.Generator().manual_seed(8))
    again, _ = aug.apply(lag_t, ang_t, torch.Generator().manual_seed(7))
    assert not torch.allclose(other, out_l) and torch.equal(again, out_l)


def _segments(n: int, seed: int) -> list[Segment]:
    rng = np.random.default_rng(seed)
    return [Segment(lag=rng.standard_normal((n, 3, 2)), ang=rng.standard_normal((n, 2)),
                    force=rng.standard_normal((n, 2)))]


def test_only_training_windows_are_augmented(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[int] = []
    orig = Augmentation.apply

    def spy(self: Augmentation, lag: torch.Tensor, ang: torch.Tensor, gen: torch.Generator) -> tuple[torch.Tensor, ...]:
        seen.append(int(lag.shape[0]))
        return orig(self, lag, ang, gen)

    monkeypatch.setattr(Augmentation, "apply", spy)
    cfg = TrainingConfig(epochs=2, batch_size=4, window_s=0.1, stride_s=0.1, patience_epochs=5)
    net = build_net("aga-tgnn", 3, 2, 2, NetConfig(lag_d1=2, hidden_size=4, graph_dim=2, aga_hidden=4))
    aug = Augmentation(0.2, 1.0, (0.1, 0.2, 0.3), (10.0, 20.0), seed=1)
    train_net(net, _segments(100, 0), _segments(60, 1), cfg, 100.0, augment=aug)
    assert sum(seen) == 2 * 10  # 10 training windows of 10 steps per epoch; validation never augmented


def _fit(seed: int, **aug: float) -> dict[str, torch.Tensor]:
    est = make_estimator("aga-tgnn", seed=seed, feature_config=small_feature_config(), **TINY, **aug)
    est.fit([synthetic_recording(8, 0)])
    return est.net_.state_dict()  # type: ignore[attr-defined,no-any-return]


def _same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return all(torch.equal(a[k], b[k]) for k in a)


def test_deterministic_per_seed_and_varies_with_seed() -> None:
    a0 = _fit(0, augment_gain=0.2, augment_angle_deg=2.0)
    assert _same(a0, _fit(0, augment_gain=0.2, augment_angle_deg=2.0))
    assert not _same(a0, _fit(0))  # the augmentation changes the training
    assert _same(_fit(0), _fit(0, augment_gain=0.0, augment_angle_deg=0.0))  # off = exactly un-augmented
    assert not _same(a0, _fit(1, augment_gain=0.2, augment_angle_deg=2.0))


def test_augmentation_seed_follows_the_estimator_seed() -> None:
    rec = synthetic_recording(4, 0)
    augs = []
    for seed in (0, 0, 1):
        est = make_estimator("lstm", seed=seed, augment_gain=0.2, feature_config=small_feature_config(), **TINY)
        est._prepare([rec])  # type: ignore[attr-defined]
        augs.append(est.augmentation())  # type: ignore[attr-defined]
    assert augs[0] == augs[1] and augs[0].seed != augs[2].seed
    lag, ang = torch.ones(2, 3, 6, 2), torch.zeros(2, 3, 4)
    x0 = augs[0].apply(lag, ang, torch.Generator().manual_seed(augs[0].seed))[0]
    x2 = augs[2].apply(lag, ang, torch.Generator().manual_seed(augs[2].seed))[0]
    assert not torch.allclose(x0, x2)


def test_resume_continues_the_augmentation_stream(tmp_path: Path) -> None:
    rec = synthetic_recording(8, 0)
    kw = dict(TINY, feature_config=small_feature_config(), augment_gain=0.2, augment_angle_deg=1.0,
              patience_epochs=50)
    straight = make_estimator("aga-tgnn", seed=0, **{**kw, "epochs": 3})
    straight.fit([rec])
    part = make_estimator("aga-tgnn", seed=0, **{**kw, "epochs": 2})
    part.fit([rec], checkpoint_dir=tmp_path)
    rest = make_estimator("aga-tgnn", seed=0, **{**kw, "epochs": 3})
    rest.fit([rec], checkpoint_dir=tmp_path, resume=True)
    assert rest.fit_info_["history"][0]["epoch"] == 1 and len(rest.fit_info_["history"]) == 3
    assert _same(straight.net_.state_dict(), rest.net_.state_dict())  # type: ignore[attr-defined]


def test_saved_with_the_model_and_old_configs_load(tmp_path: Path) -> None:
    est = make_estimator("lstm", seed=0, augment_gain=0.15, feature_config=small_feature_config(), **TINY)
    est.fit([synthetic_recording(4, 0)])
    est.save(tmp_path / "m")
    back = load_model(tmp_path / "m")
    assert back.get_params()["augment_gain"] == 0.15 and back.get_params()["augment_angle_deg"] == 0.0
    cfg_path = tmp_path / "m" / "config.json"
    cfg = json.loads(cfg_path.read_text())
    for k in ("augment_gain", "augment_angle_deg"):  # a model saved before the option existed
        cfg["hyperparameters"].pop(k)
    cfg_path.write_text(json.dumps(cfg))
    assert load_model(tmp_path / "m").get_params()["augment_gain"] == 0.0


@pytest.mark.parametrize("kw, msg", [
    ({"augment_gain": -0.1}, "augment_gain must be a finite number >= 0"),
    ({"augment_gain": float("nan")}, "augment_gain must be a finite number >= 0"),
    ({"augment_gain": 1.5}, "augment_gain is the standard deviation of the log gain"),
    ({"augment_angle_deg": -1.0}, "augment_angle_deg must be a finite number >= 0"),
    ({"augment_angle_deg": "2"}, "augment_angle_deg must be a finite number >= 0"),
])
def test_bad_strength_is_refused(kw: dict[str, object], msg: str) -> None:
    with pytest.raises(ValueError, match=msg):
        make_estimator("aga-tgnn", **kw)


def test_augmentation_needs_the_normaliser() -> None:
    with pytest.raises(ValueError, match="needs feature_mean_over_scale"):
        Augmentation(gain_sigma=0.1)
    with pytest.raises(ValueError, match="angle_scale_deg must be finite and > 0"):
        Augmentation(angle_sd_deg=1.0, angle_scale_deg=(0.0,))
    aug = Augmentation(gain_sigma=0.1, feature_mean_over_scale=(1.0, 2.0))
    with pytest.raises(ValueError, match="2 values for 3 channels"):
        aug.apply(torch.zeros(1, 2, 3, 2), torch.zeros(1, 2, 0), torch.Generator())


def test_cli_train_and_compare(tmp_path: Path) -> None:
    tr = write_recording(synthetic_recording(6, 0), tmp_path / "train.npz")
    te = write_recording(synthetic_recording(3, 1), tmp_path / "test.npz")
    runner = CliRunner()
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "fos", "--augment-gain", "0.1",
                              "--out", str(tmp_path / "f"), *FEAT])
    assert res.exit_code != 0 and "neural models only" in res.output
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "lstm", "--augment-gain", "-1",
                              "--out", str(tmp_path / "g"), *FEAT])
    assert res.exit_code != 0 and "augment_gain must be a finite number >= 0" in res.output
    assert not (tmp_path / "g").exists()
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "lstm", "--augment-gain", "0.2",
                              "--augment-angle-deg", "2", "--epochs", "1", "--out", str(tmp_path / "l"), *FEAT])
    assert res.exit_code == 0, res.output
    assert load_model(tmp_path / "l").get_params()["augment_angle_deg"] == 2.0
    res = runner.invoke(app, ["force", "compare", "--train", str(tr), "--test", str(te), "--models", "lstm,fos",
                              "--seeds", "1", "--epochs", "1", "--augment-gain", "0.2", "--out", str(tmp_path / "c"),
                              *FEAT])
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "c" / "force_compare.json").read_text())
    assert doc["augment"] == {"augment_gain": 0.2, "augment_angle_deg": 0.0, "models": ["lstm"]}
    assert doc["models"]["lstm"]["hyperparameters"]["augment_gain"] == 0.2
    assert "augment_gain" not in doc["models"]["fos"]["hyperparameters"]
    res = runner.invoke(app, ["force", "compare", "--train", str(tr), "--test", str(te), "--models", "fos",
                              "--seeds", "1", "--augment-angle-deg", "nan", "--out", str(tmp_path / "d"), *FEAT])
    assert res.exit_code != 0 and "augment_angle_deg must be a finite number >= 0" in res.output
