"""Figure 3: per EMG channel, the (denoised) raw signal, its moving RMS and the low-passed amplitude.

Reads a :class:`~myocollab.data.recording.Recording` (an artifact) and writes the figure
atomically (temporary file beside the target, then ``os.replace``). The features are computed
over the whole recording, so the low-pass state at the start of the plotted window is the
same as in training; only the plotted window is drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from myocollab.config import FeatureConfig
from myocollab.data._atomic import atomic_path
from myocollab.data.recording import Recording
from myocollab.signals.features import Denoiser, lowpass, moving_rms

__all__ = ["feature_traces", "plot_feature_figure"]


def feature_traces(rec: Recording, cfg: FeatureConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three curves of Figure 3 for every channel at the EMG rate.

    Returns
    -------
    (emg, rms, lpf) : tuple of ndarray, each shape (n, C), EMG units
        The EMG after the denoiser (raw when ``cfg.denoise`` is False), Eq. 1 and Eq. 2.
    """
    emg = Denoiser.from_config(cfg, rec.fs_hz).apply(rec.emg) if cfg.denoise else rec.emg
    rms = moving_rms(emg, cfg.rms_window)
    return emg, rms, lowpass(rms, cfg.lpf_zeta)


def plot_feature_figure(
    rec: Recording,
    cfg: FeatureConfig,
    path: str | Path,
    *,
    start_s: float = 0.0,
    seconds: float | None = 10.0,
    channels: Sequence[int] | None = None,
    dpi: int = 150,
) -> Path:
    """Draw Figure 3 and write it to ``path`` (format from the extension: png, pdf, svg).

    Parameters
    ----------
    rec : Recording
        Raw EMG recording.
    cfg : FeatureConfig
        Feature settings (window N, zeta, denoiser).
    path : str or Path
        Output file; parent folders are created.
    start_s : float
        Start of the plotted window, s after the first sample.
    seconds : float or None
        Length of the plotted window, s (None: to the end).
    channels : sequence of int, optional
        0-based channel indices to draw (default: all).
    dpi : int
        Raster resolution.

    Returns
    -------
    Path
        The written file.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    chans = list(range(rec.n_channels)) if channels is None else [int(c) for c in channels]
    bad = [c for c in chans if not 0 <= c < rec.n_channels]
    if bad or not chans:
        raise ValueError(f"channels {bad or chans} out of range: the recording has {rec.n_channels} channel(s)")
    if start_s < 0 or start_s >= rec.duration_s:
        raise ValueError(f"start_s={start_s:g} s is outside the recording (0 .. {rec.duration_s:g} s)")
    if seconds is not None and not seconds > 0:
        raise ValueError(f"seconds must be > 0, got {seconds}")
    emg, rms, lpf = feature_traces(rec, cfg)
    i0 = int(round(start_s * rec.fs_hz))
    i1 = rec.n_samples if seconds is None else min(rec.n_samples, i0 + max(2, int(round(seconds * rec.fs_hz))))
    t = rec.t[i0:i1] - rec.t[0]
    unit = rec.units.get("emg", "mV")

    fig = Figure(figsize=(10, 1.9 * len(chans) + 0.8), layout="constrained")
    axes = fig.subplots(len(chans), 1, sharex=True, squeeze=False)[:, 0]
    for ax, c in zip(axes, chans, strict=True):
        raw_label = "EMG (denoised)" if cfg.denoise else "EMG (raw)"
        ax.plot(t, emg[i0:i1, c], color="0.7", lw=0.5, label=raw_label)
        ax.plot(t, rms[i0:i1, c], color="tab:blue", lw=1.0, label=f"RMS, Eq. 1 (N={cfg.rms_window})")
        ax.plot(t, lpf[i0:i1, c], color="tab:red", lw=1.8, label=f"low-pass, Eq. 2 (zeta={cfg.lpf_zeta:g})")
        ax.set_ylabel(f"{rec.emg_names[c]}\n[{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1].set_xlabel("time [s]")
    src = Path(str(rec.meta.get("source") or rec.meta.get("session") or "")).name
    fig.suptitle(f"EMG amplitude features{f' - {src}' if src else ''} ({rec.fs_hz:g} Hz)", fontsize=10)
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or "png"
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)
    return target
