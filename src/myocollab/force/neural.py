"""Estimators around the recurrent networks of :mod:`myocollab.force.nets`.

Training runs in float32; prediction and the streaming step run a float64 copy of the trained
weights, so batch and streaming agree to rounding (about 1e-12 N) rather than to float32.
"""

from __future__ import annotations

import copy
import os
from typing import Any, ClassVar

import numpy as np
import torch

from myocollab.config import FeatureConfig
from myocollab.force.base import ForceEstimator, PreparedData
from myocollab.force.config import NetConfig, TrainingConfig
from myocollab.force.nets import ForceNet, NumpyStep, build_net
from myocollab.force.pipeline import lag_stack
from myocollab.force.training import Augmentation, Segment, TrainResult, check_augment, fingerprint, train_net

#: Offset of the augmentation generator's seed from the estimator's seed (its own stream, apart
#: from the weight initialisation (seed) and the shuffling (seed + 1)).
AUGMENT_SEED_OFFSET = 1_000_003


class NeuralForceEstimator(ForceEstimator):
    """A recurrent force network with the training recipe of section 2.2(d).

    Parameters
    ----------
    lag_d1, hidden_size, graph_dim, aga_hidden, logit_relu, graph_activation, self_loop_init
        Network shape, see :class:`~myocollab.force.config.NetConfig`.
    num_layers : int or None
        Stacked LSTM layers (None: the architecture's default, 3 for Deep-LSTM, else 1).
    epochs, batch_size, window_s, stride_s, learning_rate, weight_decay, val_fraction,
    patience_epochs, smooth_lambda, grad_clip, max_train_s, seed
        Training schedule, see :class:`~myocollab.force.config.TrainingConfig`.
    augment_gain : float
        Session-shift augmentation (:class:`~myocollab.force.training.Augmentation`): standard
        deviation of a random log gain per EMG channel and training sequence (default 0 = off).
    augment_angle_deg : float
        Standard deviation of a random offset per joint angle and training sequence, degrees
        (default 0 = off).
    feature_config : FeatureConfig, optional
        EMG feature settings (default :class:`~myocollab.config.FeatureConfig`).

    Attributes
    ----------
    net_ : ForceNet
        Trained float32 network.
    spec_, scalers_ : see :class:`~myocollab.force.base.ForceEstimator`.
    train_result_ : TrainResult or None
        History of the last :meth:`fit` (None after :meth:`load`).
    """

    arch: ClassVar[str] = ""
    default_num_layers: ClassVar[int] = 1

    net_: ForceNet

    def __init__(
        self,
        *,
        lag_d1: int = 6,
        hidden_size: int = 64,
        num_layers: int | None = None,
        graph_dim: int = 8,
        aga_hidden: int = 32,
        logit_relu: bool = True,
        graph_activation: str = "relu",
        self_loop_init: float = 2.0,
        epochs: int = 60,
        batch_size: int = 64,
        window_s: float = 2.0,
        stride_s: float = 1.0,
        learning_rate: float = 3e-3,
        weight_decay: float = 0.0,
        val_fraction: float = 0.15,
        patience_epochs: int = 8,
        smooth_lambda: float = 1e-4,
        grad_clip: float = 1.0,
        max_train_s: float | None = None,
        seed: int = 0,
        augment_gain: float = 0.0,
        augment_angle_deg: float = 0.0,
        feature_config: FeatureConfig | None = None,
    ):
        super().__init__(val_fraction=val_fraction, seed=seed, feature_config=feature_config)
        check_augment(augment_gain, augment_angle_deg)
        self.augment_gain = float(augment_gain)
        self.augment_angle_deg = float(augment_angle_deg)
        self.lag_d1 = lag_d1
        self.hidden_size = hidden_size
        self.num_layers = num_layers
        self.graph_dim = graph_dim
        self.aga_hidden = aga_hidden
        self.logit_relu = logit_relu
        self.graph_activation = graph_activation
        self.self_loop_init = self_loop_init
        self.epochs = epochs
        self.batch_size = batch_size
        self.window_s = window_s
        self.stride_s = stride_s
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.patience_epochs = patience_epochs
        self.smooth_lambda = smooth_lambda
        self.grad_clip = grad_clip
        self.max_train_s = max_train_s

    # ------------------------------------------------------------------ configs
    def net_config(self) -> NetConfig:
        return NetConfig(
            lag_d1=self.lag_d1,
            hidden_size=self.hidden_size,
            num_layers=self.num_layers if self.num_layers is not None else self.default_num_layers,
            graph_dim=self.graph_dim,
            aga_hidden=self.aga_hidden,
            logit_relu=self.logit_relu,
            graph_activation=self.graph_activation,
            self_loop_init=self.self_loop_init,
        )

    def training_config(self) -> TrainingConfig:
        return TrainingConfig(
            epochs=self.epochs,
            batch_size=self.batch_size,
            window_s=self.window_s,
            stride_s=self.stride_s,
            learning_rate=self.learning_rate,
            weight_decay=self.weight_decay,
            val_fraction=self.val_fraction,
            patience_epochs=self.patience_epochs,
            smooth_lambda=self.smooth_lambda,
            grad_clip=self.grad_clip,
            max_train_s=self.max_train_s,
            seed=self.seed,
        )

    def augmentation(self) -> Augmentation | None:
        """The training augmentation from the fitted normalisers (None when both strengths are 0)."""
        if not (self.augment_gain > 0 or self.augment_angle_deg > 0):
            return None
        f_mean, f_scale = self.scalers_["features"].affine()
        _, a_scale = self.scalers_["angles"].affine()
        return Augmentation(
            gain_sigma=self.augment_gain,
            angle_sd_deg=self.augment_angle_deg,
            feature_mean_over_scale=tuple(float(v) for v in f_mean / f_scale),
            angle_scale_deg=tuple(float(v) for v in a_scale),
            seed=int(self.seed) + AUGMENT_SEED_OFFSET,
        )

    def _build(self) -> ForceNet:
        ncfg = self.net_config()
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            return build_net(self.arch, self.spec_.n_channels, self.spec_.n_angles, self.spec_.n_forces, ncfg)

    # ------------------------------------------------------------------ fitting
    def _fit_prepared(
        self,
        data: PreparedData,
        *,
        checkpoint_dir: str | os.PathLike[str] | None,
        resume: bool,
        progress: bool,
    ) -> None:
        ncfg = self.net_config()
        tcfg = self.training_config()
        d1 = ncfg.lag_d1

        def seg(parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> list[Segment]:
            return [Segment(lag=lag_stack(e, d1), ang=a, force=f) for e, a, f in parts]

        train, val = seg(data.train), seg(data.val)
        run_id = fingerprint(
            {
                "arch": self.arch,
                # epochs / patience / budget may change between an interrupted run and its resume
                "params": {
                    k: v
                    for k, v in self.get_params().items()
                    if k not in ("epochs", "patience_epochs", "max_train_s")
                    # un-augmented runs keep the fingerprint they had before augmentation existed
                    and not (k in ("augment_gain", "augment_angle_deg") and not v)
                },
                "spec": self.spec_.to_dict(),
                "train_steps": [s.length for s in train],
                "val_steps": [s.length for s in val],
                "first": [float(train[0].force[0, 0]), float(train[0].lag[-1, 0, -1])],
            }
        )
        net = self._build()
        self.train_result_: TrainResult | None = train_net(
            net,
            train,
            val,
            tcfg,
            self.spec_.feature_config.model_rate_hz,
            checkpoint_dir=checkpoint_dir,
            resume=resume,
            run_id=run_id,
            progress=progress,
            description=self.name,
            augment=self.augmentation(),
        )
        self.net_ = net
        self._net64: ForceNet | None = None
        self._stepper: NumpyStep | None = None
        assert self.train_result_ is not None
        self.fit_info_.update(
            {
                "best_epoch": self.train_result_.best_epoch,
                "epochs_run": len(self.train_result_.history),
                "stopped_early": self.train_result_.stopped_early,
                "train_seconds": self.train_result_.seconds,
                "history": self.train_result_.history,
            }
        )

    # ------------------------------------------------------------------ inference
    @property
    def net64(self) -> ForceNet:
        """Float64 evaluation copy of :attr:`net_` (built once)."""
        self._require_fitted()
        if getattr(self, "_net64", None) is None:
            self._net64 = copy.deepcopy(self.net_).double().eval()
            for p in self._net64.parameters():
                p.requires_grad_(False)
        assert self._net64 is not None
        return self._net64

    def _predict_normalised(self, e: np.ndarray, a: np.ndarray) -> np.ndarray:
        lag = torch.from_numpy(lag_stack(e, self.net_config().lag_d1)[None].astype(np.float64))
        ang = torch.from_numpy(np.ascontiguousarray(a[None], dtype=np.float64))
        with torch.inference_mode():
            y, _ = self.net64(lag, ang)
        return y[0].numpy().astype(np.float64)

    @property
    def history_len(self) -> int:
        return int(self.net_config().lag_d1)

    @property
    def stepper(self) -> NumpyStep:
        """NumPy float64 streaming step built from the trained weights (built once)."""
        self._require_fitted()
        if getattr(self, "_stepper", None) is None:
            self._stepper = NumpyStep(self.net_)
        assert self._stepper is not None
        return self._stepper

    def init_state(self) -> Any:
        return self.stepper.init_state()

    def step_normalised(self, e_hist: np.ndarray, a_hist: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        return self.stepper.step(e_hist.T, a_hist[-1], state)

    def adjacency(self, angles_deg: np.ndarray) -> np.ndarray | None:
        """Learned A(theta) (Eq. 6-7) at postures ``angles_deg`` (P, A) degrees -> (P, C, C)."""
        self._require_fitted()
        if self.arch not in ("aga-tgnn", "aga-tgnn-literal", "fixed-tgnn"):
            return None
        a = np.asarray(angles_deg, dtype=np.float64)
        a = a.reshape(1, -1) if a.ndim == 1 else a
        if a.shape[1] != self.spec_.n_angles:
            raise ValueError(f"angles must have {self.spec_.n_angles} columns {list(self.spec_.angle_names)}, got {a.shape}")
        z = torch.from_numpy(self.scalers_["angles"].transform(a))
        with torch.inference_mode():
            adj = self.net64.adjacency(z)
        return None if adj is None else adj.numpy().copy()

    # ------------------------------------------------------------------ persistence hooks
    def _state_for_save(self) -> dict[str, Any]:
        return {k: v.detach().clone() for k, v in self.net_.state_dict().items()}

    def _restore(self, state: dict[str, Any], extra: dict[str, Any]) -> None:
        net = self._build()
        missing = set(net.state_dict()) ^ set(state)
        if missing:
            raise ValueError(f"weights do not match a {self.name!r} network: parameters {sorted(missing)[:6]} differ")
        for k, v in net.state_dict().items():
            if tuple(state[k].shape) != tuple(v.shape):
                raise ValueError(
                    f"weights do not match the configured {self.name!r} network: {k} has shape "
                    f"{tuple(state[k].shape)}, expected {tuple(v.shape)}"
                )
        net.load_state_dict(state)
        net.eval()
        self.net_ = net
        self._net64 = None
        self._stepper = None
        self.train_result_ = None


class AGATGNNEstimator(NeuralForceEstimator):
    """AGA-TGNN (Eq. 5-10): angle-guided adjacency -> graph convolution -> LSTM (+ angles) -> force."""

    name = "aga-tgnn"
    arch = "aga-tgnn"
    uses_angles = True


class AGATGNNLiteralEstimator(NeuralForceEstimator):
    """AGA-TGNN with Eq. 8 as printed: the angles act only through the adjacency A(theta)."""

    name = "aga-tgnn-literal"
    arch = "aga-tgnn-literal"
    uses_angles = True


class FixedTGNNEstimator(NeuralForceEstimator):
    """Ablation: one learned static adjacency; angles concatenated to the LSTM input."""

    name = "fixed-tgnn"
    arch = "fixed-tgnn"
    uses_angles = True


class LSTMOnlyEstimator(NeuralForceEstimator):
    """Ablation: the TGNN without its GNN (d1 lag stack of EMG features into the LSTM), no angles."""

    name = "lstm-only"
    arch = "lstm-only"
    uses_angles = False


class LSTMEstimator(NeuralForceEstimator):
    """Baseline LSTM: one layer on the current EMG feature vector and the angles per step (section 4.3)."""

    name = "lstm"
    arch = "lstm"
    uses_angles = True


class DeepLSTMEstimator(NeuralForceEstimator):
    """Baseline Deep-LSTM (after Xie et al.): three stacked LSTM layers on EMG features + angles."""

    name = "deep-lstm"
    arch = "deep-lstm"
    uses_angles = True
    default_num_layers = 3
