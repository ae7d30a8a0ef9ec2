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
from myocollab.rig import Rig, RigMismatch, RigNotice, Timing, stored_rig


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
        ``participant``, ``session``, ``source``, ``warnings`` (list of str), ``rig`` (the
        :class:`~myocollab.rig.Rig` it was recorded on, as a dict; see :meth:`check_rig`) and
        anything else a reader or the simulator wants to keep. JSON-serialisable values only.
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

    # ------------------------------------------------------------------ the rig
    @property
    def rig(self) -> Rig | None:
        """The rig stored in ``meta["rig"]`` (None for a recording written without one)."""
        d = self.meta.get("rig")
        return None if d is None else stored_rig(d, what=f"recording {self.meta.get('source', '')}".rstrip())

    def check_rig(self, rig: Rig, *, what: str | None = None, participant: bool = False) -> Recording:
        """This recording on ``rig``: checked, or resampled to the rig's EMG rate when that is safe.

        Parameters
        ----------
        rig : Rig
            The run's rig.
        what : str, optional
            Names the recording in messages (default: ``meta["source"]``).
        participant : bool
            Also require the stored rig's participant seed and arm to be ``rig``'s (a
            participant-specific use, e.g. calibrating that participant's model).

        Returns
        -------
        Recording
            ``self`` when its rate is the rig's; else a copy decimated by the whole factor
            ``fs_hz / rig.timing.emg_fs_hz`` (anti-aliased, ``scipy.signal.resample_poly``), with
            a notice in ``meta["warnings"]`` and a :class:`~myocollab.rig.RigNotice` warning.
            A recording without a stored rig is taken at its own rate (notice).

        Raises
        ------
        RigMismatch
            A rate that cannot be converted safely (slower than the rig, or not a whole
            multiple of it), a stored rig that contradicts ``fs_hz``, or (``participant``)
            another participant; the message names both values.
        """
        name = what or f"recording {self.meta.get('source', '')}".rstrip()
        d = self.meta.get("rig")
        if d is None:
            import warnings

            warnings.warn(f"{name} stores no rig (written before rigs were stored, or foreign data); "
                          f"taking it at its own EMG rate {self.fs_hz:g} Hz", RigNotice, stacklevel=2)
        else:
            mine = stored_rig(d, what=name)
            if mine.timing.emg_fs_hz != self.fs_hz:
                raise RigMismatch(
                    f"{name}: its stored rig says EMG at {mine.timing.emg_fs_hz:g} Hz but the samples are at "
                    f"{self.fs_hz:g} Hz; the file is inconsistent"
                )
            if participant:
                rig.check(mine, what=name, parts=("participant.seed", "participant.arm"))
        want = rig.timing.emg_fs_hz
        if self.fs_hz == want:
            return self
        if not _is_multiple(self.fs_hz, want):
            raise RigMismatch(
                f"timing.emg_fs_hz: {name} {self.fs_hz:g} vs this rig {want:g}; only a whole-factor "
                "down-sampling is a safe conversion; record at the rig's rate or build the rig at this one"
            )
        return self._decimate(int(round(self.fs_hz / want)), name, rig)

    def _decimate(self, factor: int, name: str, rig: Rig) -> Recording:
        import warnings

        from scipy.signal import resample_poly

        def dec(x: np.ndarray | None) -> np.ndarray | None:
            return None if x is None else resample_poly(x, 1, factor, axis=0)

        fs = self.fs_hz / factor
        emg = dec(self.emg)
        assert emg is not None
        n = emg.shape[0]
        notice = f"{name}: resampled from {self.fs_hz:g} Hz to the rig's {fs:g} Hz (anti-aliased decimation by {factor})"
        warnings.warn(notice, RigNotice, stacklevel=3)
        old = self.meta.get("rig")
        base = rig if old is None else Rig.from_dict(old)
        new_rig = Rig(replace(base.timing, emg_fs_hz=fs, angle_fs_hz=fs, model_rate_hz=rig.timing.model_rate_hz),
                      base.limits, base.participant)
        return replace(
            self,
            t=self.t[0] + np.arange(n) / fs,
            emg=emg,
            fs_hz=fs,
            angles=dec(self.angles),
            force=dec(self.force),
            meta={**self.meta, "warnings": [*self.meta.get("warnings", []), notice], "rig": new_rig.to_dict()},
        )

    def with_rig(self, rig: Rig) -> Recording:
        """A copy with ``meta["rig"]`` set to ``rig``; refused when the rig's EMG rate is not ``fs_hz``."""
        if rig.timing.emg_fs_hz != self.fs_hz:
            raise RigMismatch(f"timing.emg_fs_hz: recording {self.fs_hz:g} vs rig {rig.timing.emg_fs_hz:g}")
        return self.with_meta(rig=rig.to_dict())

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


def _is_multiple(big: float, small: float) -> bool:
    return Timing.nests(big, small)
