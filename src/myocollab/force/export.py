"""ONNX export of a neural force model's streaming step, and an onnxruntime runner for it.

The exported graph is one model step in float64:
``(lag (C, d1), ang (A,), h (L, H), c (L, H)) -> (force (K,) normalised, h', c')``.
:class:`OnnxForceModel` reads a MODEL directory (spec and normalisers from its JSON files,
the step from ``step.onnx``) and offers the same streaming-step interface as the torch
estimator, so ``StreamingForceEstimator(OnnxForceModel.load(dir))`` runs without torch
models in the loop and gives the same numbers (tested).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from myocollab.atomic import atomic_path
from myocollab.force.base import ForceEstimator
from myocollab.force.nets import ForceNet
from myocollab.force.pipeline import InputSpec

ONNX_NAME = "step.onnx"


class _StepModule(nn.Module):
    """Adapter with tensor-only inputs/outputs around :meth:`ForceNet.step`."""

    def __init__(self, net: ForceNet):
        super().__init__()
        self.net = net

    def forward(
        self, lag: torch.Tensor, ang: torch.Tensor, h: torch.Tensor, c: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        state = [(h[i], c[i]) for i in range(h.shape[0])]
        y, new = self.net.step(lag, ang, state)
        return y, torch.stack([s[0] for s in new]), torch.stack([s[1] for s in new])


def export_onnx(est: ForceEstimator, model_dir: str | os.PathLike[str], *, filename: str = ONNX_NAME) -> Path:
    """Write the streaming step of a fitted neural estimator to ``model_dir/filename``.

    The model directory itself is written first (``est.save``) when it does not exist, so the
    ONNX file always travels with the spec and normalisers it needs.

    Raises
    ------
    ValueError
        For FOS and ridge (closed form: the model directory is already a portable JSON + tensor
        file), and for models that are not one network (``aga-tgnn-residual``: ridge + network).
    """
    from myocollab.force.fos import FOSEstimator
    from myocollab.force.neural import NeuralForceEstimator

    if isinstance(est, FOSEstimator):
        raise ValueError(f"ONNX export is for the neural models; {est.name!r} needs none (its coefficients are in weights.pt)")
    if not isinstance(est, NeuralForceEstimator):
        raise ValueError(
            f"ONNX export is for the single neural models; {est.name!r} is not supported (it is not one network:"
            " serve its model directory with StreamingForceEstimator or its streaming_source())"
        )
    root = Path(model_dir)
    if not (root / "config.json").is_file():
        est.save(root)
    net = est.net64
    ncfg = net.cfg
    spec = est.spec_
    lag = torch.zeros(spec.n_channels, ncfg.lag_d1, dtype=torch.float64)
    ang = torch.zeros(spec.n_angles, dtype=torch.float64)
    h = torch.zeros(ncfg.num_layers, ncfg.hidden_size, dtype=torch.float64)
    c = torch.zeros_like(h)
    out = root / filename
    with atomic_path(out) as tmp:
        torch.onnx.export(
            _StepModule(net),
            (lag, ang, h, c),
            str(tmp),
            input_names=["lag", "ang", "h", "c"],
            output_names=["force", "h_out", "c_out"],
            dynamo=False,
            opset_version=17,
        )
    return out


class OnnxForceModel:
    """A MODEL directory's spec + normalisers + ``step.onnx``, run with onnxruntime.

    Implements the streaming-step part of :class:`~myocollab.force.base.ForceEstimator`
    (``spec_``, ``scalers_``, ``history_len``, ``init_state``, ``step_normalised``), which is all
    :class:`~myocollab.force.streaming.StreamingForceEstimator` needs.
    """

    def __init__(self, spec: InputSpec, scalers: dict[str, Any], session: Any, lag_d1: int, num_layers: int, hidden: int, name: str):
        self.spec_ = spec
        self.scalers_ = scalers
        self._session = session
        self._lag_d1 = lag_d1
        self._layers = num_layers
        self._hidden = hidden
        self.name = name

    @classmethod
    def load(cls, model_dir: str | os.PathLike[str], *, filename: str = ONNX_NAME) -> OnnxForceModel:
        import onnxruntime as ort

        from myocollab.force.io import ModelFileError, load_model

        root = Path(model_dir)
        est = load_model(root)  # validates config, normalisers and weights
        path = root / filename
        if not path.is_file():
            raise ModelFileError(f"{path} is missing; run `myocollab force export --model {root}` first")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        try:
            sess = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own exception types
            raise ModelFileError(f"{path} is not a valid ONNX model: {exc}") from exc
        ncfg = est.net_config()  # type: ignore[attr-defined]
        return cls(est.spec_, est.scalers_, sess, ncfg.lag_d1, ncfg.num_layers, ncfg.hidden_size, est.name)

    def _require_fitted(self) -> None:
        return None

    @property
    def history_len(self) -> int:
        return self._lag_d1

    def init_state(self) -> tuple[np.ndarray, np.ndarray]:
        z = np.zeros((self._layers, self._hidden), dtype=np.float64)
        return z, z.copy()

    def step_normalised(
        self, e_hist: np.ndarray, a_hist: np.ndarray, state: tuple[np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        h, c = state
        feeds = {
            "lag": np.ascontiguousarray(e_hist.T, dtype=np.float64),
            "h": h,
            "c": c,
        }
        if self.spec_.n_angles:
            feeds["ang"] = np.ascontiguousarray(a_hist[-1], dtype=np.float64)
        names = {i.name for i in self._session.get_inputs()}
        feeds = {k: v for k, v in feeds.items() if k in names}
        y, h2, c2 = self._session.run(None, feeds)
        return np.asarray(y), (np.asarray(h2), np.asarray(c2))
