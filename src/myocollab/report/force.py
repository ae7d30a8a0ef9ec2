"""Figures of the force comparison (Figures 9-11 of the paper) and heatmaps of A(theta).

Built from saved predictions and fitted models only; matplotlib with the Agg backend. Each
function writes one PNG (through a temporary file) and returns its path.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from myocollab.atomic import atomic_path  # noqa: E402


def _save(fig: Any, path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    try:
        with atomic_path(p) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight", format=p.suffix.lstrip(".").lower() or "png")
    finally:
        plt.close(fig)
    return p


def prediction_curves(
    preds: Mapping[str, Mapping[str, Any]],
    path: str | os.PathLike[str],
    *,
    display: Mapping[str, str] | None = None,
    max_seconds: float | None = 60.0,
) -> Path:
    """Estimated vs measured force per axis (one row per model, one column per axis): Fig. 9/10.

    Parameters
    ----------
    preds : mapping
        model -> {"t" (m,), "pred" (m, K), "true" (m, K), "labels" (K,)}.
    path : output PNG.
    display : model -> display name.
    max_seconds : show only the first this many seconds (None: all).
    """
    names = list(preds)
    k = preds[names[0]]["pred"].shape[1]
    fig, axes = plt.subplots(len(names), k, figsize=(4.2 * k, 2.3 * len(names)), squeeze=False, sharex=True)
    for i, name in enumerate(names):
        p = preds[name]
        t = np.asarray(p["t"]) - float(p["t"][0])
        sel = t <= max_seconds if max_seconds is not None else slice(None)
        for j in range(k):
            ax = axes[i][j]
            ax.plot(t[sel], p["true"][sel, j], color="0.2", lw=1.0, label="measured")
            ax.plot(t[sel], p["pred"][sel, j], color="tab:red", lw=0.9, alpha=0.85, label="estimated")
            if i == 0:
                ax.set_title(f"F{p['labels'][j]}")
            if j == 0:
                ax.set_ylabel(f"{(display or {}).get(name, name)}\nforce, N")
            if i == len(names) - 1:
                ax.set_xlabel("time, s")
    axes[0][0].legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def error_boxplots(
    preds: Mapping[str, Mapping[str, Any]],
    path: str | os.PathLike[str],
    *,
    display: Mapping[str, str] | None = None,
) -> Path:
    """Box plots of the absolute error per axis and model (Fig. 11); whiskers 1.5 IQR, no fliers."""
    names = list(preds)
    k = preds[names[0]]["pred"].shape[1]
    fig, axes = plt.subplots(1, k, figsize=(3.6 * k, 3.4), squeeze=False)
    for j in range(k):
        ax = axes[0][j]
        data = [np.abs(preds[n]["pred"][:, j] - preds[n]["true"][:, j]) for n in names]
        ax.boxplot(data, showfliers=False)
        ax.set_xticks(range(1, len(names) + 1))
        ax.set_xticklabels([(display or {}).get(n, n) for n in names], rotation=35, ha="right", fontsize=8)
        ax.set_title(f"|error| F{preds[names[0]]['labels'][j]}")
        ax.set_ylabel("N")
    fig.tight_layout()
    return _save(fig, path)


def representative_postures(angles_deg: np.ndarray, n: int = 4) -> np.ndarray:
    """``n`` postures (rows of ``angles_deg``) at evenly spaced quantiles of the first angle."""
    a = np.asarray(angles_deg, dtype=float)
    order = np.argsort(a[:, 0], kind="stable")
    idx = order[(np.linspace(0.05, 0.95, n) * (len(order) - 1)).astype(int)]
    return a[idx]


def adjacency_heatmaps(
    est: Any,
    rec: Any,
    path: str | os.PathLike[str],
    *,
    n_postures: int = 4,
    title: str = "",
) -> Path:
    """Heatmaps of the learned A(theta) at ``n_postures`` postures taken from ``rec``'s angles."""
    if rec.angles is None or not est.spec_.n_angles:
        raise ValueError("A(theta) heatmaps need a model and a recording with joint angles")
    postures = representative_postures(rec.angles, n_postures)
    adj = est.adjacency(postures)
    if adj is None:
        raise ValueError(f"model {est.name!r} has no adjacency")
    names = [n[:10] for n in est.spec_.emg_names]
    fig, axes = plt.subplots(1, len(postures), figsize=(3.3 * len(postures), 3.4), squeeze=False)
    vmax = float(np.max(adj))
    im = None
    for i, (ax, a) in enumerate(zip(axes[0], adj, strict=True)):
        im = ax.imshow(a, vmin=0.0, vmax=vmax, cmap="viridis")
        ax.set_xticks(range(len(names)))
        ax.set_yticks(range(len(names)))
        ax.set_xticklabels(names, rotation=60, ha="right", fontsize=7)
        ax.set_yticklabels(names if i == 0 else [], fontsize=7)
        parts = [f"{n} {v:.0f}°" for n, v in zip(est.spec_.angle_names, postures[i], strict=True)]
        ang = "\n".join(", ".join(parts[k : k + 2]) for k in range(0, len(parts), 2))
        ax.set_title(ang, fontsize=7)
    if im is not None:
        fig.colorbar(im, ax=list(axes[0]), shrink=0.8, label="A_ij")
    if title:
        fig.suptitle(f"{title}: learned adjacency A(θ) (rows: receiving node)", fontsize=9)
    return _save(fig, path)
