"""CLI commands ``myocollab data features`` and ``myocollab data plot`` (Eq. 1-2, Figure 3).

Registered onto :data:`myocollab.cli.data.app` by decoration; ``myocollab.cli`` imports this
module so that the commands exist.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.markup import escape

from myocollab.cli._common import console, fail, show_recording_warnings
from myocollab.cli.data import _COLUMNS_HELP, _FORMAT_HELP, _columns, app
from myocollab.config import FeatureConfig

if TYPE_CHECKING:
    from myocollab.data.recording import Recording

__all__ = ["features", "plot"]


def _config(rms_window: int | None, zeta: float | None, model_rate: float | None, no_denoise: bool) -> FeatureConfig:
    base = FeatureConfig()
    try:
        return FeatureConfig(
            rms_window=base.rms_window if rms_window is None else rms_window,
            lpf_zeta=base.lpf_zeta if zeta is None else zeta,
            model_rate_hz=base.model_rate_hz if model_rate is None else model_rate,
            denoise=not no_denoise,
        )
    except ValueError as e:
        fail(escape(str(e)))


def _read(file: Path, format: str, columns: str | None) -> Recording:
    from myocollab.data.io import read_any
    from myocollab.data.validate import RecordingError

    try:
        with console.status(f"reading {file}"):
            rec = read_any(file, format, _columns(columns))
    except RecordingError as e:
        fail(f"invalid: {escape(str(e))}")
    show_recording_warnings(rec, f"in {file}")
    return rec


@app.command("features")
def features(
    file: Path = typer.Argument(..., help="Recording with raw EMG (any format `data check` reads)."),
    out: Path = typer.Option(..., "--out", "-o", help="Output recording (.npz, .h5 or .csv)."),
    columns: str | None = typer.Option(None, "--columns", help=_COLUMNS_HELP),
    format: str = typer.Option("auto", "--format", "-f", help=_FORMAT_HELP),
    no_denoise: bool = typer.Option(False, "--no-denoise", help="Skip the causal band-pass/notch before the RMS."),
    rms_window: int | None = typer.Option(None, "--rms-window", help="N of Eq. 1, samples (default 64)."),
    zeta: float | None = typer.Option(None, "--zeta", help="zeta of Eq. 2 (default 0.00628)."),
    model_rate: float | None = typer.Option(
        None, "--model-rate", help="Rate of the written features, Hz (default 100; the EMG rate must be a multiple)."
    ),
) -> None:
    """Compute EMG amplitude features (denoise -> RMS, Eq. 1 -> low-pass, Eq. 2) and decimate.

    Writes a recording whose EMG columns are the features (units "<EMG unit> RMS") at the model
    rate; time, angles and force are kept at the same instants (the last EMG sample of each
    block). The feature settings go into the output's metadata.
    """
    import numpy as np

    from myocollab.data.io import write_recording
    from myocollab.data.recording import Recording
    from myocollab.data.validate import RecordingError
    from myocollab.signals.features import Denoiser, decimate, extract_features

    cfg = _config(rms_window, zeta, model_rate, no_denoise)
    rec = _read(file, format, columns)
    try:
        factor = cfg.decimation(rec.fs_hz)
    except ValueError as e:
        fail(escape(f"{file}: {e}; e.g. --model-rate {rec.fs_hz:.9g} keeps every sample (factor 1)"))
    notes = Denoiser.from_config(cfg, rec.fs_hz).notes if cfg.denoise else []
    with console.status(f"featurising {rec.n_samples} x {rec.n_channels} samples"):
        feats = decimate(extract_features(rec.emg, rec.fs_hz, cfg), factor)
    if feats.shape[0] < 2:
        fail(f"{file}: only {feats.shape[0]} feature sample(s) at {cfg.model_rate_hz:g} Hz; the recording is too short")
    settings = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(cfg).items()}
    meta = {
        **rec.meta,
        "warnings": [*rec.meta.get("warnings", []), *(f"denoiser: {n}" for n in notes)],
        "features": {**settings, "source_fs_hz": rec.fs_hz, "decimation": factor, "denoiser_notes": list(notes)},
    }
    out_rec = Recording(
        t=decimate(rec.t, factor),
        emg=feats,
        fs_hz=rec.fs_hz / factor,
        angles=None if rec.angles is None else decimate(rec.angles, factor),
        force=None if rec.force is None else decimate(rec.force, factor),
        emg_names=rec.emg_names,
        angle_names=rec.angle_names,
        force_names=rec.force_names,
        units={**rec.units, "emg": f"{rec.units.get('emg', 'mV')} RMS"},
        meta=meta,
    )
    try:
        write_recording(out_rec, out)
    except (RecordingError, ValueError) as e:
        fail(escape(f"cannot write {out}: {e}"))
    for n in notes:
        console.print(f"[yellow]denoiser:[/] {escape(n)}", highlight=False)
    console.print(
        f"[green]wrote[/] {escape(str(out))}: {feats.shape[0]} x {feats.shape[1]} features at "
        f"{out_rec.fs_hz:g} Hz (from {rec.fs_hz:g} Hz, factor {factor}; N={cfg.rms_window}, "
        f"zeta={cfg.lpf_zeta:g}, denoise={'on' if cfg.denoise else 'off'}; "
        f"range {float(np.min(feats)):.4g} .. {float(np.max(feats)):.4g} {out_rec.units['emg']})",
        highlight=False,
        soft_wrap=True,
    )


@app.command("plot")
def plot(
    file: Path = typer.Argument(..., help="Recording with raw EMG."),
    out: Path = typer.Option(..., "--out", "-o", help="Figure file (.png, .pdf or .svg)."),
    columns: str | None = typer.Option(None, "--columns", help=_COLUMNS_HELP),
    format: str = typer.Option("auto", "--format", "-f", help=_FORMAT_HELP),
    start: float = typer.Option(0.0, "--start", help="Start of the plotted window, s."),
    seconds: float = typer.Option(10.0, "--seconds", help="Length of the plotted window, s (0: whole recording)."),
    channel: list[int] | None = typer.Option(None, "--channel", "-c", help="1-based channel(s) to draw (repeat)."),
    no_denoise: bool = typer.Option(False, "--no-denoise", help="Show and use the raw EMG, without the denoiser."),
    rms_window: int | None = typer.Option(None, "--rms-window", help="N of Eq. 1, samples (default 64)."),
    zeta: float | None = typer.Option(None, "--zeta", help="zeta of Eq. 2 (default 0.00628)."),
) -> None:
    """Figure 3: per channel the EMG, its moving RMS (Eq. 1) and the low-passed amplitude (Eq. 2)."""
    from myocollab.report.features import plot_feature_figure

    cfg = _config(rms_window, zeta, None, no_denoise)
    rec = _read(file, format, columns)
    bad = [c for c in channel or [] if not 1 <= c <= rec.n_channels]
    if bad:
        fail(f"--channel {bad[0]}: {file} has channels 1..{rec.n_channels}")
    chans = None if not channel else [c - 1 for c in channel]
    try:
        with console.status("drawing"):
            path = plot_feature_figure(rec, cfg, out, start_s=start, seconds=None if seconds == 0 else seconds,
                                       channels=chans)
    except ValueError as e:
        fail(escape(f"{file}: {e}"))
    console.print(f"[green]wrote[/] {escape(str(path))}", highlight=False)
