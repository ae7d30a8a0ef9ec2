"""Training of the recurrent force networks (section 2.2(d), Eq. 9-10).

Truncated-BPTT windows cut from each chronological training segment (a window never spans two
segments or two splits), mini-batch Adam, loss Eq. 10 in normalised force units, early stopping
on the validation segments (run from a zero state over their full length, as in prediction),
one checkpoint per epoch and resume after an interruption. Randomness comes from one seeded
``torch.Generator`` for shuffling and a forked, seeded RNG for the initial weights; the caller's
global RNG state is left as it was. An optional session-shift augmentation (:class:`Augmentation`,
off by default) draws from its own seeded generator, so it never changes the shuffling order.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from myocollab.atomic import atomic_path
from myocollab.force.config import TrainingConfig
from myocollab.force.nets import ForceNet

CHECKPOINT_NAME = "checkpoint.pt"


@dataclass(frozen=True)
class Segment:
    """One contiguous stretch of normalised model-rate data.

    Attributes
    ----------
    lag : ndarray, shape (T, C, d1)
    ang : ndarray, shape (T, A)
    force : ndarray, shape (T, K)
    """

    lag: np.ndarray
    ang: np.ndarray
    force: np.ndarray

    @property
    def length(self) -> int:
        return int(self.force.shape[0])


@dataclass(frozen=True)
class Augmentation:
    """Training-time session-shift augmentation: random electrode gains and angle-sensor offsets.

    Each training sequence (one window of a mini-batch, every epoch anew) gets its own draw,
    constant over the window, like a session's electrode placement and sensor biases:

    * EMG gain per channel ``g_c = exp(gain_sigma * N(0, 1))`` (log-normal, median 1) applied to
      the *raw* amplitude: in normalised units ``z' = g z + (g - 1) m / s`` with ``m``, ``s`` the
      feature normaliser's mean and scale (so ``z'`` is exactly ``normalise(g * raw)``);
    * angle offset per angle ``d_j = angle_sd_deg * N(0, 1)`` degrees: ``z' = z + d / s_j``.

    Validation windows are never augmented (early stopping sees the recorded data).

    Attributes
    ----------
    gain_sigma : float
        Standard deviation of the log gain (>= 0; 0 = no gain jitter).
    angle_sd_deg : float
        Standard deviation of the angle offset, degrees (>= 0; 0 = none).
    feature_mean_over_scale : tuple of float, length C
        ``m_c / s_c`` of the feature normaliser.
    angle_scale_deg : tuple of float, length A
        ``s_j`` of the angle normaliser, degrees.
    seed : int
        Seed of the augmentation's own ``torch.Generator``.
    """

    gain_sigma: float = 0.0
    angle_sd_deg: float = 0.0
    feature_mean_over_scale: tuple[float, ...] = ()
    angle_scale_deg: tuple[float, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        check_augment(self.gain_sigma, self.angle_sd_deg)
        if self.gain_sigma > 0 and not self.feature_mean_over_scale:
            raise ValueError("Augmentation: gain_sigma > 0 needs feature_mean_over_scale (one value per channel)")
        if self.angle_sd_deg > 0 and any(not (np.isfinite(v) and v > 0) for v in self.angle_scale_deg):
            raise ValueError(f"Augmentation: angle_scale_deg must be finite and > 0, got {self.angle_scale_deg}")

    @property
    def active(self) -> bool:
        return self.gain_sigma > 0 or (self.angle_sd_deg > 0 and len(self.angle_scale_deg) > 0)

    def apply(self, lag: torch.Tensor, ang: torch.Tensor, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """Augmented copies of one mini-batch.

        Parameters
        ----------
        lag : Tensor, shape (B, T, C, d1), normalised features
        ang : Tensor, shape (B, T, A), normalised angles
        gen : torch.Generator
            Draws, in this order: gains (B, C) when ``gain_sigma`` > 0, offsets (B, A) when
            ``angle_sd_deg`` > 0 and A > 0.

        Returns
        -------
        lag, ang : Tensors of the same shapes (new tensors; the inputs are not modified)
        """
        b, _, c, _ = lag.shape
        if self.gain_sigma > 0:
            if len(self.feature_mean_over_scale) != c:
                raise ValueError(f"Augmentation: feature_mean_over_scale has {len(self.feature_mean_over_scale)} "
                                 f"values for {c} channels")
            g = torch.exp(self.gain_sigma * torch.randn(b, c, generator=gen, dtype=lag.dtype))
            mos = torch.as_tensor(self.feature_mean_over_scale, dtype=lag.dtype)
            lag = g[:, None, :, None] * lag + ((g - 1.0) * mos)[:, None, :, None]
        a = ang.shape[-1]
        if self.angle_sd_deg > 0 and a > 0:
            if len(self.angle_scale_deg) != a:
                raise ValueError(f"Augmentation: angle_scale_deg has {len(self.angle_scale_deg)} values for {a} angles")
            d = self.angle_sd_deg * torch.randn(b, a, generator=gen, dtype=ang.dtype)
            ang = ang + (d / torch.as_tensor(self.angle_scale_deg, dtype=ang.dtype))[:, None, :]
        return lag, ang


def check_augment(gain_sigma: float, angle_sd_deg: float) -> None:
    """Refuse an augmentation strength that is not a finite number >= 0 (naming the option)."""
    for name, v in (("augment_gain", gain_sigma), ("augment_angle_deg", angle_sd_deg)):
        if not (isinstance(v, int | float) and np.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    if gain_sigma > 1.0:
        raise ValueError(f"augment_gain is the standard deviation of the log gain; {gain_sigma!r} > 1 "
                         f"(gains beyond x0.37-2.7 for one sigma) is not a session shift")


@dataclass
class TrainResult:
    """What :func:`train_net` reports.

    Attributes
    ----------
    history : list of dict
        Per epoch: ``epoch``, ``train_loss``, ``train_mse``, ``val_mse``, ``seconds``.
    best_epoch : int
        Epoch whose weights were kept (lowest validation MSE; the last epoch without validation).
    stopped_early : bool
    seconds : float
        Wall time of this call (not counting epochs done before a resume).
    resumed_from_epoch : int
        Epochs already done when training resumed (0 for a fresh run).
    """

    history: list[dict[str, float]]
    best_epoch: int
    stopped_early: bool
    seconds: float
    resumed_from_epoch: int


def make_windows(segments: Sequence[Segment], window: int, stride: int) -> tuple[torch.Tensor, ...]:
    """Cut every segment into windows of ``window`` steps, ``stride`` apart.

    A segment shorter than ``window`` gives no window (the caller shortens ``window`` first).
    The last window of a segment is aligned to its end so no tail is wasted.

    Returns
    -------
    lag (N, window, C, d1), ang (N, window, A), force (N, window, K) : float32 tensors
    """
    lags, angs, fs = [], [], []
    for seg in segments:
        if seg.length < window:
            continue
        starts = list(range(0, seg.length - window + 1, stride))
        if starts[-1] != seg.length - window:
            starts.append(seg.length - window)
        for s in starts:
            lags.append(seg.lag[s : s + window])
            angs.append(seg.ang[s : s + window])
            fs.append(seg.force[s : s + window])
    if not lags:
        raise ValueError(f"no training window of {window} steps fits the training data")
    return (
        torch.as_tensor(np.stack(lags), dtype=torch.float32),
        torch.as_tensor(np.stack(angs), dtype=torch.float32),
        torch.as_tensor(np.stack(fs), dtype=torch.float32),
    )


def smoothness_penalty(adj: torch.Tensor | None) -> torch.Tensor:
    """Mean over batch and steps of ||A[t] - A[t-1]||_F^2 (the lambda term of Eq. 10).

    Parameters
    ----------
    adj : Tensor, shape (B, T, C, C), or None (networks without a graph: penalty 0)
    """
    if adj is None or adj.shape[1] < 2:
        return torch.zeros(())
    d = adj[:, 1:] - adj[:, :-1]
    return (d * d).sum(dim=(-2, -1)).mean()


def eq10_loss(
    pred: torch.Tensor, target: torch.Tensor, adj: torch.Tensor | None, smooth_lambda: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Loss of Eq. 10: MSE (Eq. 9, mean over steps and axes) + lambda * smoothness; returns (loss, mse)."""
    mse = torch.mean((pred - target) ** 2)
    return mse + smooth_lambda * smoothness_penalty(adj), mse


@torch.no_grad()
def _val_mse(net: ForceNet, segments: Sequence[Segment]) -> float:
    total, count = 0.0, 0
    for seg in segments:
        lag = torch.as_tensor(seg.lag[None], dtype=torch.float32)
        ang = torch.as_tensor(seg.ang[None], dtype=torch.float32)
        y = torch.as_tensor(seg.force[None], dtype=torch.float32)
        pred, _ = net(lag, ang)
        total += float(torch.sum((pred - y) ** 2))
        count += int(y.numel())
    return total / max(count, 1)


@contextlib.contextmanager
def deterministic_torch() -> Iterator[None]:
    """Turn on ``torch.use_deterministic_algorithms`` for the block and restore the setting after."""
    was = torch.are_deterministic_algorithms_enabled()
    warn_only = torch.is_deterministic_algorithms_warn_only_enabled()
    torch.use_deterministic_algorithms(True, warn_only=True)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(was, warn_only=warn_only)


def fingerprint(obj: Any) -> str:
    """Short stable hash of a JSON-serialisable object (identifies a training run for resume)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def train_net(
    net: ForceNet,
    train: Sequence[Segment],
    val: Sequence[Segment],
    cfg: TrainingConfig,
    model_rate_hz: float,
    *,
    checkpoint_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    run_id: str = "",
    progress: bool = False,
    description: str = "train",
    augment: Augmentation | None = None,
) -> TrainResult:
    """Train ``net`` in place and leave the best-validation weights in it.

    Parameters
    ----------
    net : ForceNet
        Freshly initialised network (float32).
    train, val : sequences of Segment
        Normalised training and validation stretches (``val`` may be empty: then the last epoch
        is kept and there is no early stopping).
    cfg : TrainingConfig
    model_rate_hz : float
        Converts ``window_s``/``stride_s`` to steps.
    checkpoint_dir : path, optional
        Write ``checkpoint.pt`` there after every epoch.
    resume : bool
        Continue from ``checkpoint_dir/checkpoint.pt`` when it exists and belongs to ``run_id``.
    run_id : str
        Fingerprint of data + hyperparameters; a checkpoint of another run is refused.
    progress : bool
        Show a rich progress bar with the losses.
    augment : Augmentation, optional
        Session-shift augmentation of the training windows (None or inactive: none; the
        training is then exactly the un-augmented one).
    """
    t_start = time.perf_counter()
    shortest = min(seg.length for seg in train)
    window = max(2, min(int(round(cfg.window_s * model_rate_hz)), shortest))
    stride = max(1, int(round(cfg.stride_s * model_rate_hz)))
    lag_w, ang_w, y_w = make_windows(train, window, stride)
    n_windows = lag_w.shape[0]

    gen = torch.Generator().manual_seed(cfg.seed + 1)
    aug = augment if augment is not None and augment.active else None
    aug_gen = torch.Generator().manual_seed(aug.seed) if aug is not None else None
    opt = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
    history: list[dict[str, float]] = []
    best_val = float("inf")
    best_state = copy.deepcopy(net.state_dict())
    best_epoch = 0
    bad_epochs = 0
    start_epoch = 0
    stopped_early = False

    ckpt_path = Path(checkpoint_dir) / CHECKPOINT_NAME if checkpoint_dir is not None else None
    if ckpt_path is not None:
        ckpt_path.parent.mkdir(parents=True, exist_ok=True)
    if resume and ckpt_path is not None and ckpt_path.exists():
        try:
            ck = torch.load(ckpt_path, weights_only=True)
        except Exception as exc:  # noqa: BLE001 - any failure means the file is unusable
            raise ValueError(f"checkpoint {ckpt_path} cannot be read ({exc}); delete it to start afresh") from exc
        if ck.get("run_id") != run_id:
            raise ValueError(
                f"checkpoint {ckpt_path} belongs to another run (data or hyperparameters differ); "
                "delete it or use another checkpoint directory"
            )
        net.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        gen.set_state(ck["generator"])
        if aug_gen is not None:
            if "aug_generator" not in ck:
                raise ValueError(f"checkpoint {ckpt_path} was written without augmentation; delete it to start afresh")
            aug_gen.set_state(ck["aug_generator"])
        history = list(ck["history"])
        best_val = float(ck["best_val"])
        best_state = ck["best_model"]
        best_epoch = int(ck["best_epoch"])
        bad_epochs = int(ck["bad_epochs"])
        start_epoch = int(ck["epoch"])
        stopped_early = bool(ck.get("stopped_early", False))

    resumed_from = start_epoch
    prog_ctx: Any = contextlib.nullcontext()
    task = None
    if progress:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        prog_ctx = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.fields[losses]}"),
            transient=False,
        )
    with prog_ctx as prog, deterministic_torch():
        if progress:
            task = prog.add_task(description, total=cfg.epochs, completed=start_epoch, losses="")
        for epoch in range(start_epoch, cfg.epochs):
            if stopped_early:
                break
            if cfg.max_train_s is not None and time.perf_counter() - t_start > cfg.max_train_s:
                break
            t_ep = time.perf_counter()
            net.train()
            perm = torch.randperm(n_windows, generator=gen)
            tot_loss = tot_mse = 0.0
            n_batches = 0
            for b in range(0, n_windows, cfg.batch_size):
                idx = perm[b : b + cfg.batch_size]
                lag_b, ang_b = lag_w[idx], ang_w[idx]
                if aug is not None:
                    assert aug_gen is not None
                    lag_b, ang_b = aug.apply(lag_b, ang_b, aug_gen)
                pred, adj = net(lag_b, ang_b)
                loss, mse = eq10_loss(pred, y_w[idx], adj, cfg.smooth_lambda)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.grad_clip > 0:
                    torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
                opt.step()
                tot_loss += float(loss.detach())
                tot_mse += float(mse.detach())
                n_batches += 1
            net.eval()
            val_mse = _val_mse(net, val) if val else float("nan")
            rec = {
                "epoch": epoch + 1,
                "train_loss": tot_loss / n_batches,
                "train_mse": tot_mse / n_batches,
                "val_mse": val_mse,
                "seconds": time.perf_counter() - t_ep,
            }
            history.append(rec)
            if not val:
                best_state = copy.deepcopy(net.state_dict())
                best_epoch = epoch + 1
            elif val_mse < best_val:
                best_val = val_mse
                best_state = copy.deepcopy(net.state_dict())
                best_epoch = epoch + 1
                bad_epochs = 0
            else:
                bad_epochs += 1
                if bad_epochs >= cfg.patience_epochs:
                    stopped_early = True
            if ckpt_path is not None:
                _save_checkpoint(
                    ckpt_path,
                    {
                        "run_id": run_id,
                        "epoch": epoch + 1,
                        "model": net.state_dict(),
                        "optimizer": opt.state_dict(),
                        "generator": gen.get_state(),
                        "history": history,
                        "best_val": best_val,
                        "best_model": best_state,
                        "best_epoch": best_epoch,
                        "bad_epochs": bad_epochs,
                        "stopped_early": stopped_early,
                        **({"aug_generator": aug_gen.get_state()} if aug_gen is not None else {}),
                    },
                )
            if task is not None:
                prog.update(
                    task,
                    advance=1,
                    losses=f"train {rec['train_mse']:.4f}  val {val_mse:.4f}  best@{best_epoch}",
                )
    net.load_state_dict(best_state)
    net.eval()
    return TrainResult(
        history=history,
        best_epoch=best_epoch,
        stopped_early=stopped_early,
        seconds=time.perf_counter() - t_start,
        resumed_from_epoch=resumed_from,
    )
