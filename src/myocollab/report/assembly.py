"""Figures of the assembly world: a trial's trajectories and Figure 6 (demonstration phases).

Both read saved artifacts only (a :class:`~myocollab.sim.assembly.task.TrialRecord` or its JSON
dict, a :class:`~myocollab.data.demos.Demonstration`) and write the file atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.config import F_STOP_N

__all__ = ["PHASE_COLORS", "phase_spans", "plot_demo_phases", "plot_trial"]

#: Shading of the four sub-motions (T1..T4 of Figure 6).
PHASE_COLORS: dict[str, str] = {"accel": "#f6c85f", "rapid": "#9dd866", "decel": "#6fb3d2", "fine": "#ca8bd6"}
_PHASE_LABEL = {"accel": "T1 Accel", "rapid": "T2 RT", "decel": "T3 Decel", "fine": "T4 FA"}
_AXES = ("X", "Y", "Z")


def phase_spans(t_s: np.ndarray, phases: Sequence[str]) -> list[tuple[str, float, float]]:
    """Contiguous runs of equal phase labels as ``(phase, t_start, t_end)``.

    Parameters
    ----------
    t_s : ndarray, shape (N,), s
        Sample times.
    phases : sequence of str, length N
        Label per sample.
    """
    t = np.asarray(t_s, dtype=np.float64)
    if len(phases) != t.shape[0]:
        raise ValueError(f"phase_spans: {len(phases)} labels for {t.shape[0]} samples")
    if t.shape[0] == 0:
        return []
    dt = float(np.median(np.diff(t))) if t.shape[0] > 1 else 0.0
    spans: list[tuple[str, float, float]] = []
    start = 0
    for i in range(1, len(phases) + 1):
        if i == len(phases) or phases[i] != phases[start]:
            spans.append((str(phases[start]), float(t[start]), float(t[i - 1] + dt)))
            start = i
    return spans


def _shade(ax: Any, spans: list[tuple[str, float, float]], label: bool) -> None:
    seen: set[str] = set()
    for ph, a, b in spans:
        lab = _PHASE_LABEL.get(ph, ph) if label and ph not in seen else None
        seen.add(ph)
        ax.axvspan(a, b, color=PHASE_COLORS.get(ph, "#dddddd"), alpha=0.35, lw=0, label=lab)


def _save(fig: Any, path: str | Path) -> Path:
    from myocollab.data._atomic import atomic_path

    p = Path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp, dpi=150, bbox_inches="tight", format=p.suffix.lstrip(".") or "png")
    return p


def plot_trial(record: Any, path: str | Path, title: str | None = None) -> Path:
    """Position, force and velocity of one trial against time, sub-motions shaded.

    Parameters
    ----------
    record : TrialRecord or dict
        A trial (``TrialRecord`` or its ``to_dict()`` form).
    path : str or Path
        Output image (.png, .pdf, .svg).
    title : str, optional
        Figure title (default: outcome, time, error, peak contact force).

    Returns
    -------
    Path
        The written file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from myocollab.sim.assembly.task import TrialRecord

    rec = TrialRecord.from_dict(record) if isinstance(record, dict) else record
    t = rec.t_s
    spans = phase_spans(t, rec.phase)
    fig, axs = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for ax in axs:
        _shade(ax, spans, label=ax is axs[0])
    for k in range(3):
        axs[0].plot(t, 1e3 * rec.position_m[:, k], label=f"{_AXES[k]}")
        axs[1].plot(t, rec.force_obs_n[:, k], label=f"F{_AXES[k].lower()} seen")
        axs[1].plot(t, rec.force_true_n[:, k], ls=":", color=f"C{k}", lw=0.8)
        axs[2].plot(t, 1e3 * rec.velocity_achieved_m_s[:, k], label=f"v{_AXES[k].lower()} achieved")
        axs[2].plot(t, 1e3 * rec.velocity_cmd_m_s[:, k], ls=":", color=f"C{k}", lw=0.8)
    axs[3].plot(t, rec.contact_force_n, color="k", label="peak contact force")
    axs[3].axhline(float(rec.meta.get("config", {}).get("f_stop_n", F_STOP_N)), color="r", ls="--", label="safety stop")
    axs[0].set_ylabel("peg tip (mm)\nhole = 0")
    axs[1].set_ylabel("hand force (N)\nsolid: seen, dotted: true")
    axs[2].set_ylabel("velocity (mm/s)\nsolid: achieved, dotted: cmd")
    axs[3].set_ylabel("contact (N)")
    axs[3].set_xlabel("time (s)")
    for ax in axs:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=4)
    if title is None:
        outcome = "assembled" if rec.success else ("safety stop" if rec.safety_stop else "not assembled")
        at = f"{rec.assembly_time_s:.2f} s" if rec.assembly_time_s is not None else "-"
        title = (
            f"{outcome}: time {at}, error {rec.assembly_error_mm:.2f} mm, "
            f"peak contact {rec.peak_contact_force_n:.1f} N"
        )
    fig.suptitle(title)
    fig.tight_layout()
    try:
        return _save(fig, path)
    finally:
        plt.close(fig)


def plot_demo_phases(
    demo: Any, path: str | Path, axis: int = 1, phases: Sequence[str] | None = None, title: str | None = None
) -> Path:
    """Figure 6: a demonstration's force (a) and speed (b) along one axis, sub-motions shaded.

    Parameters
    ----------
    demo : Demonstration
        One demonstration (``t``, ``force``, ``velocity``).
    path : str or Path
        Output image.
    axis : int
        0, 1 or 2 for X, Y, Z (paper: Y).
    phases : sequence of str, optional
        Label per sample; default ``demo.meta["phase"]`` (the leader's planned sub-motion).
    title : str, optional
        Figure title.

    Returns
    -------
    Path
        The written file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis}")
    labels = list(phases) if phases is not None else list(demo.meta.get("phase", []))
    if not labels:
        raise ValueError(
            "plot_demo_phases: the demonstration has no phase labels (meta['phase']); pass phases=... "
            "(simulated demonstrations carry them; CSV files do not keep metadata, use .npz or .h5)"
        )
    t = np.asarray(demo.t)
    spans = phase_spans(t, labels)
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax in (a, b):
        _shade(ax, spans, label=ax is a)
        ax.grid(alpha=0.3)
    a.plot(t, demo.force[:, axis], color="C3")
    a.set_ylabel(f"arm force F{_AXES[axis].lower()} (N)")
    a.set_title("(a) arm force", fontsize=10)
    b.plot(t, 1e3 * demo.velocity[:, axis], color="C0")
    b.set_ylabel(f"speed v{_AXES[axis].lower()} (mm/s)")
    b.set_xlabel("time (s)")
    b.set_title("(b) speed", fontsize=10)
    a.legend(loc="upper right", fontsize=8, ncol=4)
    fig.suptitle(title or f"Leader-follower demonstration {demo.meta.get('demo_id', '')}: {_AXES[axis]} direction")
    fig.tight_layout()
    try:
        return _save(fig, path)
    finally:
        plt.close(fig)
