"""Figures of the collaborative controllers, from saved artifacts only.

* Figure 12: reward curves of pre-training (per iteration, X axis) and task training (per
  episode, mean per-step reward over the axes), with the demonstration's reward level (2).
* Figure 13: operator force and robot speed over one evaluation trial, per controller.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.atomic import atomic_path


def _savefig(fig: Any, path: Path, dpi: int = 120) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=path.suffix.lstrip(".").lower() or "png")
    return path


def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    if x.size == 0 or n <= 1:
        return x
    n = min(n, x.size)
    c = np.cumsum(np.insert(x, 0, 0.0))
    head = c[1:n] / np.arange(1, n)
    return np.concatenate([head, (c[n:] - c[:-n]) / n])


def plot_reward_curves(curves: Mapping[str, Any] | str | Path, out_png: str | Path, title: str = "") -> Path:
    """Figure 12 from a ``curves.json`` (or its dict).

    Parameters
    ----------
    curves : mapping or path
        ``pretrain_reward`` (per iteration), ``task_mean_reward`` (per episode) and
        ``demo_reward_level``.
    out_png : path
        Output image.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = json.loads(Path(curves).read_text()) if isinstance(curves, str | Path) else dict(curves)
    level = float(c.get("demo_reward_level", 2.0))
    pre = np.asarray(c.get("pretrain_reward", []), dtype=float)
    task = np.asarray(c.get("task_mean_reward", []), dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    ax = axes[0]
    if pre.size:
        ax.plot(pre, color="tab:blue", alpha=0.25, lw=0.6, label="per iteration")
        ax.plot(_moving_average(pre, 100), color="tab:blue", lw=1.6, label="moving mean (100)")
    ax.axhline(level, color="k", ls="--", lw=1, label=f"demonstration level ({level:g})")
    ax.set(xlabel="pre-training iteration (50 ms cycle)", ylabel="reward (X axis, Eq. 18)", title="(a) pre-training")
    ax.legend(fontsize=8, loc="lower right")
    ax = axes[1]
    if task.size:
        ep = np.arange(1, task.size + 1)
        ax.plot(ep, task, "o-", color="tab:blue", ms=3, lw=1, label="mean reward per episode")
        if task.size >= 3:
            coef = np.polyfit(ep, task, deg=min(2, task.size - 1))
            ax.plot(ep, np.polyval(coef, ep), color="tab:red", lw=1.5, label="fitted trend")
    ax.axhline(level, color="k", ls="--", lw=1, label=f"demonstration level ({level:g})")
    ax.set(xlabel="task-training episode", ylabel="mean per-step reward (3 axes)", title="(b) task training")
    ax.legend(fontsize=8, loc="lower right")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = _savefig(fig, Path(out_png))
    plt.close(fig)
    return out


def plot_figure13(result: Mapping[str, Any] | str | Path, out_png: str | Path, dpi: int = 120) -> Path:
    """Figure 13 from an ``assembly_compare.json`` (or its dict): force and speed of trial 0 per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = json.loads(Path(result).read_text()) if isinstance(result, str | Path) else dict(result)
    traces: dict[str, Any] = r.get("figure13_traces", {})
    if not traces:
        raise ValueError("the result holds no 'figure13_traces'")
    names = list(traces)
    fig, axes = plt.subplots(len(names), 2, figsize=(11, 2.4 * len(names)), squeeze=False)
    colors = ("tab:blue", "tab:orange", "tab:green")
    for i, name in enumerate(names):
        tr = traces[name]
        t = np.asarray(tr["t_s"], dtype=float)
        f = np.asarray(tr["force_n"], dtype=float).reshape(-1, 3)
        v = 1000.0 * np.asarray(tr["velocity_m_s"], dtype=float).reshape(-1, 3)
        for k, axis in enumerate("xyz"):
            axes[i, 0].plot(t, f[:, k], color=colors[k], lw=1, label=f"F{axis}")
            axes[i, 1].plot(t, v[:, k], color=colors[k], lw=1, label=f"v{axis}")
        axes[i, 0].set_ylabel(f"{name}\nforce (N)")
        axes[i, 1].set_ylabel("speed (mm/s)")
        if i == 0:
            axes[i, 0].legend(fontsize=7, ncol=3)
            axes[i, 1].legend(fontsize=7, ncol=3)
    for j in range(2):
        axes[-1, j].set_xlabel("time (s)")
    fig.suptitle("Operator force seen by the controller and commanded robot speed (evaluation trial 0)")
    fig.tight_layout()
    out = _savefig(fig, Path(out_png), dpi=dpi)
    plt.close(fig)
    return out
