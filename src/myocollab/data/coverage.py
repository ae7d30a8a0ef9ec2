"""Does a calibration recording cover the postures (and signal levels) of the task?

A force model is fitted on one calibration session and then used during the task. Where the task
takes the arm to postures the calibration never visited, the model extrapolates. This module
measures that, on any recordings (simulated or real, any channel count, angles optional):

* per joint angle: the calibrated range (the ``q_low``-``q_high`` quantiles of the calibration
  session, 0.5 %-99.5 % by default, so single outliers do not count as coverage), the target's
  range, and the fraction of target samples outside the calibrated range;
* the fraction of target samples outside on **at least one** angle;
* the distance (deg, Euclidean over all angles) from each target posture to the nearest
  calibration posture: median, 95th percentile, max;
* the same range statistics for each EMG channel's amplitude (moving RMS over 100 ms blocks, in
  the EMG unit) and each force axis, when both recordings have them.

:func:`recording_coverage` compares recordings; :func:`posture_coverage` compares bare arrays
(e.g. postures of a task's workspace computed by inverse kinematics). :func:`plot_coverage` draws
the figure. Nothing here depends on a force model.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.data.recording import Recording

#: Default quantiles of the calibration data that define its covered range.
Q_LOW, Q_HIGH = 0.005, 0.995
#: At most this many calibration points go into the nearest-posture search (evenly subsampled).
MAX_CALIB_POINTS = 60_000
#: Block length of the EMG amplitude used for the amplitude coverage, s.
EMG_BLOCK_S = 0.1


@dataclass(frozen=True)
class RangeStats:
    """Coverage of one group of columns (angles, EMG amplitudes or force axes).

    Attributes
    ----------
    names : tuple of str
        Column names.
    calib_range : ndarray, shape (D, 2)
        Covered range per column (quantiles ``q_low``, ``q_high`` of the calibration).
    target_range : ndarray, shape (D, 2)
        Min and max of the target per column.
    outside : ndarray, shape (D,)
        Fraction of target samples outside the covered range, per column.
    outside_any : float
        Fraction of target samples outside on at least one column.
    unit : str
    """

    names: tuple[str, ...]
    calib_range: np.ndarray
    target_range: np.ndarray
    outside: np.ndarray
    outside_any: float
    unit: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "unit": self.unit,
            "outside_any": float(self.outside_any),
            "columns": {
                n: {
                    "calib_range": [float(v) for v in self.calib_range[i]],
                    "target_range": [float(v) for v in self.target_range[i]],
                    "outside": float(self.outside[i]),
                }
                for i, n in enumerate(self.names)
            },
        }


@dataclass(frozen=True)
class CoverageReport:
    """What :func:`recording_coverage` / :func:`posture_coverage` found.

    Attributes
    ----------
    angles : RangeStats or None
        Joint-angle coverage (None when either side has no angles).
    nearest_deg : dict
        ``median``, ``p95``, ``max`` distance from target postures to the nearest calibration
        posture, deg (empty without angles).
    emg : RangeStats or None
        EMG amplitude coverage (100 ms block RMS), when both sides have EMG with the same channels.
    force : RangeStats or None
        Force coverage per axis, when both sides have force with the same axes.
    n_calib, n_target : int
        Samples compared.
    quantiles : tuple of float
        ``(q_low, q_high)`` used for the calibrated range.
    notes : list of str
        What could not be compared, and why.
    """

    angles: RangeStats | None
    nearest_deg: dict[str, float]
    emg: RangeStats | None
    force: RangeStats | None
    n_calib: int
    n_target: int
    quantiles: tuple[float, float]
    notes: list[str] = field(default_factory=list)

    @property
    def outside_fraction(self) -> float | None:
        """Fraction of target samples outside the calibrated posture range on >= 1 angle."""
        return None if self.angles is None else float(self.angles.outside_any)

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_calib": self.n_calib,
            "n_target": self.n_target,
            "quantiles": list(self.quantiles),
            "angles": None if self.angles is None else self.angles.to_dict(),
            "nearest_posture_deg": dict(self.nearest_deg),
            "emg_amplitude": None if self.emg is None else self.emg.to_dict(),
            "force": None if self.force is None else self.force.to_dict(),
            "notes": list(self.notes),
        }

    def warning(self, max_outside: float = 0.2) -> str | None:
        """A warning naming the numbers when more than ``max_outside`` of the target postures
        lie outside the calibrated range (None otherwise, or without angles)."""
        if self.angles is None or self.angles.outside_any <= max_outside:
            return None
        worst = int(np.argmax(self.angles.outside))
        name = self.angles.names[worst]
        lo, hi = self.angles.calib_range[worst]
        tlo, thi = self.angles.target_range[worst]
        return (
            f"{100 * self.angles.outside_any:.0f}% of the task's samples lie outside the calibrated posture range "
            f"on at least one angle (threshold {100 * max_outside:.0f}%); worst: {name} calibrated "
            f"{lo:.1f}..{hi:.1f} deg, task {tlo:.1f}..{thi:.1f} deg ({100 * self.angles.outside[worst]:.0f}% "
            f"outside); nearest calibration posture median {self.nearest_deg.get('median', float('nan')):.1f} deg "
            "away. Calibrate over the task's workspace (simulate participant --protocol workstation)."
        )

    def markdown(self) -> str:
        """The report as Markdown tables."""
        lines = [f"Calibration samples {self.n_calib}, target samples {self.n_target}; covered range = "
                 f"{100 * self.quantiles[0]:g}-{100 * self.quantiles[1]:g} % quantiles of the calibration.", ""]
        for title, st in (("Joint angles", self.angles), ("EMG amplitude (100 ms RMS)", self.emg),
                          ("Force", self.force)):
            if st is None:
                continue
            lines += [f"**{title}** ({st.unit}): outside on at least one column: {100 * st.outside_any:.1f} %", "",
                      "| column | calibrated range | target range | target outside |", "|---|---|---|---|"]
            for i, n in enumerate(st.names):
                c, t = st.calib_range[i], st.target_range[i]
                lines.append(f"| {n} | {c[0]:.3g} .. {c[1]:.3g} | {t[0]:.3g} .. {t[1]:.3g} | {100 * st.outside[i]:.1f} % |")
            lines.append("")
        if self.nearest_deg:
            d = self.nearest_deg
            lines += [f"Nearest calibration posture: median {d['median']:.2f} deg, 95th percentile {d['p95']:.2f} deg, "
                      f"max {d['max']:.2f} deg.", ""]
        lines += [f"Note: {n}" for n in self.notes]
        return "\n".join(lines).rstrip() + "\n"


def range_stats(
    calib: np.ndarray, target: np.ndarray, names: Sequence[str], unit: str, quantiles: tuple[float, float] = (Q_LOW, Q_HIGH)
) -> RangeStats:
    """Covered range of ``calib`` (n, D) and how much of ``target`` (m, D) lies outside it."""
    c = np.asarray(calib, dtype=np.float64)
    t = np.asarray(target, dtype=np.float64)
    if c.ndim != 2 or t.ndim != 2 or c.shape[1] != t.shape[1] or c.shape[1] != len(names):
        raise ValueError(f"range_stats: calibration {c.shape} and target {t.shape} need the same {len(names)} columns")
    if c.shape[0] == 0 or t.shape[0] == 0:
        raise ValueError("range_stats: calibration and target need at least one sample each")
    lo, hi = np.quantile(c, quantiles[0], axis=0), np.quantile(c, quantiles[1], axis=0)
    out = (t < lo) | (t > hi)
    return RangeStats(
        names=tuple(names),
        calib_range=np.stack([lo, hi], axis=1),
        target_range=np.stack([t.min(axis=0), t.max(axis=0)], axis=1),
        outside=out.mean(axis=0),
        outside_any=float(out.any(axis=1).mean()),
        unit=unit,
    )


def nearest_distance(calib: np.ndarray, target: np.ndarray, max_points: int = MAX_CALIB_POINTS) -> np.ndarray:
    """Euclidean distance from each target row (m, D) to the nearest calibration row (n, D)."""
    from scipy.spatial import cKDTree

    c = np.asarray(calib, dtype=np.float64)
    step = max(1, int(np.ceil(c.shape[0] / max_points)))
    d, _ = cKDTree(c[::step]).query(np.asarray(target, dtype=np.float64))
    return np.asarray(d, dtype=np.float64)


def posture_coverage(
    calib_angles: np.ndarray,
    target_angles: np.ndarray,
    names: Sequence[str],
    *,
    quantiles: tuple[float, float] = (Q_LOW, Q_HIGH),
    unit: str = "deg",
) -> CoverageReport:
    """Coverage of ``target_angles`` (m, A) by ``calib_angles`` (n, A), both in degrees."""
    st = range_stats(calib_angles, target_angles, names, unit, quantiles)
    d = nearest_distance(calib_angles, target_angles)
    return CoverageReport(
        angles=st,
        nearest_deg={"median": float(np.median(d)), "p95": float(np.percentile(d, 95)), "max": float(d.max())},
        emg=None,
        force=None,
        n_calib=int(np.shape(calib_angles)[0]),
        n_target=int(np.shape(target_angles)[0]),
        quantiles=quantiles,
    )


def block_rms(emg: np.ndarray, fs_hz: float, block_s: float = EMG_BLOCK_S) -> np.ndarray:
    """RMS of each channel over consecutive ``block_s`` blocks (after removing the channel mean): (n_blocks, C)."""
    x = np.asarray(emg, dtype=np.float64)
    n = max(1, int(round(block_s * fs_hz)))
    k = x.shape[0] // n
    if k == 0:
        return np.sqrt(np.mean((x - x.mean(axis=0)) ** 2, axis=0, keepdims=True))
    x = x[: k * n] - x.mean(axis=0)
    return np.asarray(np.sqrt(np.mean(x.reshape(k, n, -1) ** 2, axis=1)))


def _label(rec: Recording) -> str:
    for key in ("path", "source", "session"):
        if rec.meta.get(key):
            return str(rec.meta[key])
    return "<in memory>"


def recording_coverage(
    calib: Recording,
    targets: Recording | Sequence[Recording],
    *,
    quantiles: tuple[float, float] = (Q_LOW, Q_HIGH),
) -> CoverageReport:
    """How well the calibration recording covers the target recordings (see the module docstring).

    Parameters
    ----------
    calib : Recording
        The calibration session.
    targets : Recording or sequence of Recording
        Task recordings (e.g. assembly trials); pooled.

    Raises
    ------
    ValueError
        When the targets disagree with each other (channels, angles, force axes), naming both.
    """
    tg = [targets] if isinstance(targets, Recording) else list(targets)
    if not tg:
        raise ValueError("recording_coverage: no target recordings")
    notes: list[str] = []
    first = tg[0]
    for r in tg[1:]:
        for attr in ("emg_names", "angle_names", "force_names"):
            if tuple(getattr(r, attr)) != tuple(getattr(first, attr)):
                raise ValueError(
                    f"target recordings disagree: {_label(r)} has {attr} {list(getattr(r, attr))}, "
                    f"{_label(first)} has {list(getattr(first, attr))}"
                )
    angles = None
    nearest: dict[str, float] = {}
    n_target = sum(r.n_samples for r in tg)
    if calib.angles is None or first.angles is None:
        who = "the calibration" if calib.angles is None else "the target"
        notes.append(f"no posture coverage: {who} has no joint angles")
    elif tuple(calib.angle_names) != tuple(first.angle_names):
        notes.append(f"no posture coverage: calibration angles {list(calib.angle_names)} differ from the "
                     f"target's {list(first.angle_names)}")
    else:
        ta = np.concatenate([r.angles for r in tg if r.angles is not None])
        rep = posture_coverage(calib.angles, ta, calib.angle_names, quantiles=quantiles, unit=calib.units.get("angles", "deg"))
        angles, nearest = rep.angles, rep.nearest_deg
    emg = None
    if tuple(calib.emg_names) == tuple(first.emg_names):
        if any(r.fs_hz != calib.fs_hz for r in tg):
            notes.append("EMG amplitudes compared although the sample rates differ "
                         f"({calib.fs_hz:g} Hz calibration, {sorted({r.fs_hz for r in tg})} Hz target)")
        ce = block_rms(calib.emg, calib.fs_hz)
        te = np.concatenate([block_rms(r.emg, r.fs_hz) for r in tg])
        emg = range_stats(ce, te, calib.emg_names, calib.units.get("emg", "?"), quantiles)
    else:
        notes.append(f"no EMG coverage: calibration channels {list(calib.emg_names)} differ from the target's "
                     f"{list(first.emg_names)}")
    force = None
    if calib.force is not None and first.force is not None and tuple(calib.force_names) == tuple(first.force_names):
        tf = np.concatenate([r.force for r in tg if r.force is not None])
        force = range_stats(calib.force, tf, calib.force_names, calib.units.get("force", "N"), quantiles)
    elif calib.force is None or first.force is None:
        notes.append("no force coverage: " + ("the calibration" if calib.force is None else "the target") + " has no force")
    return CoverageReport(angles=angles, nearest_deg=nearest, emg=emg, force=force, n_calib=calib.n_samples,
                          n_target=n_target, quantiles=quantiles, notes=notes)


def plot_coverage(
    report: CoverageReport,
    path: str | os.PathLike[str],
    calib_angles: np.ndarray | None = None,
    target_angles: np.ndarray | None = None,
    title: str = "",
) -> Path:
    """Figure: per-column covered vs target ranges (and an angle-pair scatter when arrays are given)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from myocollab.atomic import atomic_path

    groups = [(n, s) for n, s in (("joint angles", report.angles), ("EMG amplitude", report.emg), ("force", report.force))
              if s is not None]
    scatter = calib_angles is not None and target_angles is not None and report.angles is not None
    ncols = len(groups) + (1 if scatter else 0)
    fig, axes = plt.subplots(1, max(ncols, 1), figsize=(4.2 * max(ncols, 1), 3.8), squeeze=False)
    for ax, (gname, st) in zip(axes[0], groups, strict=False):
        y = np.arange(len(st.names))
        c, t = st.calib_range, st.target_range
        ax.barh(y + 0.18, c[:, 1] - c[:, 0], left=c[:, 0], height=0.34, color="tab:blue", alpha=0.7, label="calibrated")
        ax.barh(y - 0.18, t[:, 1] - t[:, 0], left=t[:, 0], height=0.34, color="tab:orange", alpha=0.7, label="target")
        ax.set_yticks(y, [f"{n}\n{100 * st.outside[i]:.0f}% out" for i, n in enumerate(st.names)], fontsize=7)
        ax.set_title(f"{gname} ({st.unit}); {100 * st.outside_any:.0f}% outside", fontsize=9)
        ax.legend(fontsize=7)
    if scatter:
        assert calib_angles is not None and target_angles is not None and report.angles is not None
        ax = axes[0][-1]
        names = report.angles.names
        i = 0
        j = int(np.argmax(report.angles.outside[1:]) + 1) if len(names) > 1 else 0
        cs = calib_angles[:: max(1, calib_angles.shape[0] // 5000)]
        ts = target_angles[:: max(1, target_angles.shape[0] // 5000)]
        ax.scatter(cs[:, i], cs[:, j], s=2, alpha=0.3, color="tab:blue", label="calibration")
        ax.scatter(ts[:, i], ts[:, j], s=2, alpha=0.3, color="tab:orange", label="target")
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
        med = report.nearest_deg.get("median", float("nan"))
        ax.set_title(f"postures; nearest calibration posture median {med:.1f} deg", fontsize=9)
        ax.legend(fontsize=7, markerscale=4)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = Path(path)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return out
