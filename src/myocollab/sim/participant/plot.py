"""An overview figure of a simulated (or any 6-EMG/4-angle/3-force) session."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from myocollab.atomic import atomic_path
from myocollab.data.recording import Recording


def plot_session(rec: Recording, path: str | Path, start_s: float = 0.0, seconds: float = 20.0) -> Path:
    """Force, joint angles and raw EMG with its 64-sample moving RMS, stacked on one time axis.

    Parameters
    ----------
    rec : Recording
        Needs EMG; angles and force are drawn when present.
    path : str or Path
        Figure file (.png, .pdf or .svg), written atomically.
    start_s, seconds : float
        Window to draw, s (``seconds <= 0``: to the end).

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise ValueError(f"{path}: figure must be .png, .pdf or .svg")
    i0 = max(int(round(start_s * rec.fs_hz)), 0)
    i1 = rec.n_samples if seconds <= 0 else min(rec.n_samples, i0 + int(round(seconds * rec.fs_hz)))
    if i1 <= i0:
        raise ValueError(f"window start {start_s} s is past the end of the recording ({rec.duration_s:g} s)")
    t = rec.t[i0:i1]
    rows = [("force", rec.force, rec.force_names, "N"), ("angles", rec.angles, rec.angle_names, "deg")]
    rows = [r for r in rows if r[1] is not None]
    n_rows = len(rows) + rec.n_channels
    fig, axes = plt.subplots(n_rows, 1, sharex=True, figsize=(11, 1.3 * n_rows + 1.2), squeeze=False)
    axes = axes[:, 0]
    for ax, (name, arr, names, unit) in zip(axes, rows, strict=False):
        assert arr is not None
        for j, label in enumerate(names):
            ax.plot(t, arr[i0:i1, j], lw=0.8, label=label)
        ax.set_ylabel(f"{name} ({unit})")
        ax.legend(loc="upper right", fontsize=7, ncol=len(names))
    window = 64
    for c in range(rec.n_channels):
        ax = axes[len(rows) + c]
        x = rec.emg[i0:i1, c]
        rms = np.sqrt(np.convolve(x * x, np.ones(window) / window, mode="full")[: len(x)])
        ax.plot(t, x, lw=0.3, color="0.6")
        ax.plot(t, rms, lw=0.9, color="C3")
        ax.set_ylabel(f"{rec.emg_names[c]}\n(mV)", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    title = ", ".join(f"{k} {rec.meta[k]}" for k in ("participant", "session", "arm") if k in rec.meta)
    fig.suptitle(f"Session overview: {title}" if title else "Session overview", fontsize=10)
    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path
