"""The :class:`Recording`: one session of synchronised EMG, joint angles and force.

Every reader returns one, every writer takes one, the simulated participant produces one,
and the online recorder writes one. Arrays are stored as float64 in SI-ish units that the
field uses: EMG in mV, angles in degrees, force in N, time in s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from myocollab.config import ANGLE_NAMES, FORCE_NAMES


@dataclass(frozen=True, eq=False)
class Recording:
    """Uniformly sampled EMG with optional joint angles and hand force.

    Attributes
    ----------
    t : ndarray, shape (n,), s
        Sample times, strictly increasing.
    emg : ndarray, shape (n, C), mV
        Raw (not rectified) EMG, one column per channel; any C >= 1.
    fs_hz : float
        Sample rate of all arrays, Hz.
    angles : ndarray, shape (n, A), degrees, or None
        Joint angles; A is 4 for the paper's set (elbow, shoulder_x, shoulder_y,
        shoulder_z), any count for other data, None when not recorded.
    force : ndarray, shape (n, K), N, or None
        Hand force in the robot base frame (K = 3 for fx, fy, fz; 1 for a grip force),
        None when no force sensor is present (live data).
    emg_names, angle_names, force_names : tuple of str
        Column names; their lengths equal the array widths.
    units : dict
        Unit per stream, e.g. ``{"emg": "mV", "angles": "deg", "force": "N"}``.
    meta : dict
        ``participant``, ``session``, ``source``, ``warnings`` (list of str) and anything
        else a reader or the simulator wants to keep. JSON-serialisable values only.
    """

    t: np.ndarray
    emg: np.ndarray
    fs_hz: float
    angles: np.ndarray | None = None
    force: np.ndarray | None = None
    emg_names: tuple[str, ...] = ()
    angle_names: tuple[str, ...] = ()
    force_names: tuple[str, ...] = ()
    units: dict[str, str] = field(default_factory=lambda: {"emg": "mV", "angles": "deg", "force": "N", "t": "s"})
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        emg = np.asarray(self.emg, dtype=np.float64)
        if t.ndim != 1:
            raise ValueError(f"Recording.t must be 1-D, got shape {t.shape}")
        if emg.ndim == 1:
            emg = emg[:, None]
        if emg.ndim != 2 or emg.shape[0] != t.shape[0]:
            raise ValueError(f"Recording.emg must have shape (n={t.shape[0]}, C), got {emg.shape}")
        if not self.fs_hz > 0:
            raise ValueError(f"Recording.fs_hz must be > 0, got {self.fs_hz}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "emg", emg)
        object.__setattr__(self, "fs_hz", float(self.fs_hz))
        emg_names = tuple(self.emg_names) or tuple(f"emg{i + 1}" for i in range(emg.shape[1]))
        if len(emg_names) != emg.shape[1]:
            raise ValueError(f"Recording.emg_names has {len(emg_names)} names for {emg.shape[1]} EMG channels")
        object.__setattr__(self, "emg_names", emg_names)
        for attr, names_attr, default in (
            ("angles", "angle_names", ANGLE_NAMES),
            ("force", "force_names", FORCE_NAMES),
        ):
            arr = getattr(self, attr)
            names = tuple(getattr(self, names_attr))
            if arr is None:
                object.__setattr__(self, names_attr, ())
                continue
            arr = np.asarray(arr, dtype=np.float64)
            if arr.ndim == 1:
                arr = arr[:, None]
            if arr.ndim != 2 or arr.shape[0] != t.shape[0]:
                raise ValueError(f"Recording.{attr} must have shape (n={t.shape[0]}, k), got {arr.shape}")
            if not names:
                names = default if arr.shape[1] == len(default) else tuple(f"{attr}{i + 1}" for i in range(arr.shape[1]))
            if len(names) != arr.shape[1]:
                raise ValueError(f"Recording.{names_attr} has {len(names)} names for {arr.shape[1]} columns")
            object.__setattr__(self, attr, arr)
            object.__setattr__(self, names_attr, names)
        meta = dict(self.meta)
        meta.setdefault("warnings", [])
        object.__setattr__(self, "meta", meta)
        object.__setattr__(self, "units", dict(self.units))

    # ------------------------------------------------------------------ properties
    @property
    def n_samples(self) -> int:
        """Number of samples n."""
        return int(self.t.shape[0])

    @property
    def n_channels(self) -> int:
        """Number of EMG channels C."""
        return int(self.emg.shape[1])

    @property
    def duration_s(self) -> float:
        """Duration covered by the samples, s (n / fs)."""
        return self.n_samples / self.fs_hz

    @property
    def has_angles(self) -> bool:
        return self.angles is not None

    @property
    def has_force(self) -> bool:
        return self.force is not None

    # ------------------------------------------------------------------ helpers
    def slice(self, start: int, stop: int) -> Recording:
        """Samples ``start:stop`` as a new recording (metadata copied)."""
        return replace(
            self,
            t=self.t[start:stop],
            emg=self.emg[start:stop],
            angles=None if self.angles is None else self.angles[start:stop],
            force=None if self.force is None else self.force[start:stop],
            meta={**self.meta, "warnings": list(self.meta.get("warnings", []))},
        )

    def drop_emg(self, names: Sequence[str]) -> Recording:
        """A copy without the EMG channels ``names``; they are listed in ``meta["dropped_emg"]``.

        Raises ``ValueError`` naming the available channels when a name is unknown, or when no
        channel would remain.
        """
        unknown = [n for n in names if n not in self.emg_names]
        if unknown:
            raise ValueError(f"no EMG channel(s) {unknown}; the channels are {list(self.emg_names)}")
        keep = [j for j, n in enumerate(self.emg_names) if n not in set(names)]
        if not keep:
            raise ValueError(f"dropping {list(names)} would leave no EMG channel")
        dropped = [*self.meta.get("dropped_emg", []), *(n for n in self.emg_names if n in set(names))]
        return replace(
            self,
            emg=self.emg[:, keep],
            emg_names=tuple(self.emg_names[j] for j in keep),
            meta={**self.meta, "warnings": list(self.meta.get("warnings", [])), "dropped_emg": dropped},
        )

    def with_meta(self, **updates: Any) -> Recording:
        """A copy with ``meta`` updated by ``updates``."""
        return replace(self, meta={**self.meta, **updates})

    def equals(self, other: Recording, *, atol: float = 0.0) -> bool:
        """True when arrays, names, rate, units and metadata all match (arrays within ``atol``)."""

        def same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
            if a is None or b is None:
                return a is None and b is None
            return a.shape == b.shape and bool(np.allclose(a, b, atol=atol, rtol=0.0, equal_nan=True))

        return (
            same(self.t, other.t)
            and same(self.emg, other.emg)
            and same(self.angles, other.angles)
            and same(self.force, other.force)
            and self.fs_hz == other.fs_hz
            and self.emg_names == other.emg_names
            and self.angle_names == other.angle_names
            and self.force_names == other.force_names
            and self.units == other.units
            and self.meta == other.meta
        )
