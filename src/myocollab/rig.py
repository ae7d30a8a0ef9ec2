"""The rig: one frozen description of the set-up that every artifact carries.

A :class:`Rig` holds the three things a recording, a force model, a controller checkpoint,
a set of skill criteria and a runtime session log must agree on:

* :class:`Timing`: EMG rate, joint-angle rate, force-model rate, control cycle, physics step;
* :class:`~myocollab.config.SafetyLimits`: per-axis velocity limit, force stop, watchdog cycles;
* :class:`RigParticipant`: who (participant seed, arm backend, recording session).

It is built once at the edge (the CLI, the demo, tests) and passed down; every stage reads its
numbers from it instead of a default of its own. The numbers' defaults are defined once, in
:mod:`myocollab.config`. The rig is validated once, at construction (rates nest, limits
positive), and round-trips through JSON (:meth:`Rig.to_dict` / :meth:`Rig.from_dict`).

On load an artifact's stored rig is compared with the rig of the run (:meth:`Rig.check`): a
mismatch is refused with :class:`RigMismatch`, whose message names each differing field with
both values. An artifact written before rigs were stored loads with the default rig and a
:class:`RigNotice` warning (:func:`stored_rig`). Conversions that are safe (resampling a
recording to the rig's EMG rate) are done by the artifact's owner with a notice.

This module imports only :mod:`myocollab.config`: it sits at the bottom of the import graph.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from myocollab.config import (
    ANGLE_FS_HZ,
    CONTROL_CYCLE_S,
    EMG_FS_HZ,
    MODEL_RATE_HZ,
    PHYSICS_STEP_S,
    SafetyLimits,
    _whole_multiple,
)

__all__ = ["PARTS", "RIG_FORMAT", "Rig", "RigMismatch", "RigNotice", "RigParticipant", "Timing", "stored_rig"]

#: ``format`` tag of a serialised rig.
RIG_FORMAT = "myocollab-rig"
#: Version of the serialised rig.
RIG_VERSION = 1
#: The three parts of a rig, the names :meth:`Rig.check` takes.
PARTS: tuple[str, ...] = ("timing", "limits", "participant")


class RigMismatch(ValueError):
    """An artifact was made for another rig (the message names each field and both values)."""


class RigNotice(UserWarning):
    """A rig was assumed or a safe conversion was made (old artifact, resampled recording)."""


def _positive(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0):
        raise ValueError(f"{owner}.{name} must be a finite number > 0, got {value!r}")


def _nest(big: float, small: float) -> bool:
    """``big`` is a whole multiple of ``small`` (both > 0)."""
    return big >= small * (1 - 1e-12) and _whole_multiple(big, small)


@dataclass(frozen=True)
class Timing:
    """Rates and periods of the set-up.

    Attributes
    ----------
    emg_fs_hz : float
        EMG sample rate, Hz.
    angle_fs_hz : float
        Joint-angle sample rate, Hz; the EMG rate is a whole multiple of it (the simulator and
        the aligned recordings carry angles at the EMG rate: equal rates).
    model_rate_hz : float
        Rate of the force models' input features (``FeatureConfig.model_rate_hz``), Hz; the EMG
        rate is a whole multiple of it.
    control_cycle_s : float
        Control cycle, s; a whole number of EMG samples, and a whole multiple of
        ``physics_step_s`` (the force model may step faster or slower than the cycle).
    physics_step_s : float
        Physics step of the simulated world, s.
    """

    emg_fs_hz: float = EMG_FS_HZ
    angle_fs_hz: float = ANGLE_FS_HZ
    model_rate_hz: float = MODEL_RATE_HZ
    control_cycle_s: float = CONTROL_CYCLE_S
    physics_step_s: float = PHYSICS_STEP_S

    def __post_init__(self) -> None:
        for f in fields(self):
            _positive("Timing", f.name, getattr(self, f.name))
            object.__setattr__(self, f.name, float(getattr(self, f.name)))
        for big, small in (("emg_fs_hz", "model_rate_hz"), ("emg_fs_hz", "angle_fs_hz")):
            self._require_multiple(big, small, "Hz")
        n_emg = self.emg_fs_hz * self.control_cycle_s
        if n_emg < 1 - 1e-9 or abs(n_emg - round(n_emg)) > 1e-6:
            raise ValueError(
                f"Timing: control_cycle_s ({self.control_cycle_s:g} s) must be a whole number of EMG samples "
                f"at emg_fs_hz={self.emg_fs_hz:g} Hz (got {n_emg:g})"
            )
        self._require_multiple("control_cycle_s", "physics_step_s", "s")

    def _require_multiple(self, big: str, small: str, unit: str) -> None:
        """Refuse a field ``big`` that is not a whole multiple of the field ``small`` (both named)."""
        b, m = getattr(self, big), getattr(self, small)
        if not _nest(b, m):
            raise ValueError(f"Timing: {big} ({b:g} {unit}) must be a whole multiple of {small} ({m:g} {unit})")

    @staticmethod
    def nests(big: float, small: float) -> bool:
        """``big`` is a whole multiple of ``small`` (the rule the rates follow)."""
        return _nest(big, small)

    @property
    def emg_per_cycle(self) -> int:
        """EMG samples per control cycle."""
        return int(round(self.emg_fs_hz * self.control_cycle_s))

    @property
    def physics_per_cycle(self) -> int:
        """Physics steps per control cycle."""
        return int(round(self.control_cycle_s / self.physics_step_s))

    @property
    def decimation(self) -> int:
        """EMG samples per model step."""
        return int(round(self.emg_fs_hz / self.model_rate_hz))


@dataclass(frozen=True)
class RigParticipant:
    """Who is on the rig.

    Attributes
    ----------
    seed : int
        Participant identity (the simulated participant's seed; a real participant's number), >= 0.
    arm : str
        Arm backend of the simulated participant (``"light"``, ``"myoarm"``); for real data the
        label of the arm model the estimator was calibrated against.
    session : int
        Recording session (electrode placement) the run uses, >= 0 (default 1: the demo's
        calibration session, whose electrodes stay on for the assembly trials).
    """

    seed: int = 0
    arm: str = "light"
    session: int = 1

    def __post_init__(self) -> None:
        for name in ("seed", "session"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"RigParticipant.{name} must be an integer >= 0, got {v!r}")
        if not isinstance(self.arm, str) or not self.arm:
            raise ValueError(f"RigParticipant.arm must be a non-empty string, got {self.arm!r}")


def _part_from_dict(cls: type[Any], d: Any, where: str) -> Any:
    if not isinstance(d, dict):
        raise ValueError(f"{where} must be a JSON object, got {type(d).__name__}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {unknown}; known: {sorted(known)}")
    try:
        return cls(**d)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


@dataclass(frozen=True)
class Rig:
    """Timing, safety limits and participant of one run (see the module docstring).

    Attributes
    ----------
    timing : Timing
    limits : SafetyLimits
    participant : RigParticipant
    """

    timing: Timing = field(default_factory=Timing)
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    participant: RigParticipant = field(default_factory=RigParticipant)

    def __post_init__(self) -> None:
        for name, cls in (("timing", Timing), ("limits", SafetyLimits), ("participant", RigParticipant)):
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"Rig.{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")

    # ------------------------------------------------------------------ construction
    @classmethod
    def build(
        cls,
        *,
        participant_seed: int = 0,
        arm: str = "light",
        session: int = 1,
        **overrides: Any,
    ) -> Rig:
        """A rig from flat keywords: any :class:`Timing` or :class:`SafetyLimits` field by name.

        ``Rig.build(arm="myoarm", control_cycle_s=0.01, v_max_m_s=0.01)``. Unknown names are
        refused, naming them.
        """
        t_names = {f.name for f in fields(Timing)}
        l_names = {f.name for f in fields(SafetyLimits)}
        unknown = sorted(set(overrides) - t_names - l_names)
        if unknown:
            raise ValueError(f"Rig.build: unknown field(s) {unknown}; known: {sorted(t_names | l_names)}")
        return cls(
            Timing(**{k: v for k, v in overrides.items() if k in t_names}),
            SafetyLimits(**{k: v for k, v in overrides.items() if k in l_names}),
            RigParticipant(participant_seed, arm, session),
        )

    def with_participant(self, **changes: Any) -> Rig:
        """A copy with participant fields (``seed``, ``arm``, ``session``) changed."""
        return replace(self, participant=replace(self.participant, **changes))

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict (the inverse of :meth:`from_dict`)."""
        return {
            "format": RIG_FORMAT,
            "version": RIG_VERSION,
            "timing": asdict(self.timing),
            "limits": asdict(self.limits),
            "participant": asdict(self.participant),
        }

    @classmethod
    def from_dict(cls, d: Any) -> Rig:
        """Rebuild from :meth:`to_dict` output; a wrong format, unknown or invalid field is named."""
        if not isinstance(d, dict):
            raise ValueError(f"rig must be a JSON object, got {type(d).__name__}")
        if d.get("format") != RIG_FORMAT:
            raise ValueError(f"rig: field 'format' must be {RIG_FORMAT!r}, got {d.get('format')!r}")
        if int(d.get("version", -1)) > RIG_VERSION:
            raise ValueError(f"rig: version {d.get('version')} is newer than this myocollab reads ({RIG_VERSION})")
        unknown = sorted(set(d) - {"format", "version", *PARTS})
        if unknown:
            raise ValueError(f"rig: unknown field(s) {unknown}")
        return cls(
            _part_from_dict(Timing, d.get("timing", {}), "rig.timing"),
            _part_from_dict(SafetyLimits, d.get("limits", {}), "rig.limits"),
            _part_from_dict(RigParticipant, d.get("participant", {}), "rig.participant"),
        )

    def to_json(self) -> str:
        """Compact JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Rig:
        """Inverse of :meth:`to_json`."""
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"rig: not valid JSON ({exc})") from exc
        return cls.from_dict(d)

    def describe(self) -> str:
        """One line naming every field (for notices and logs)."""
        return _describe(self)

    # ------------------------------------------------------------------ comparison
    def differences(self, other: Rig, parts: Iterable[str] = PARTS) -> list[tuple[str, Any, Any]]:
        """``(part.field, this value, other value)`` for every field of ``parts`` that differs.

        ``parts`` holds part names (``"timing"``) or single fields (``"timing.emg_fs_hz"``).
        """
        out: list[tuple[str, Any, Any]] = []
        for item in parts:
            part, _, only = item.partition(".")
            if part not in PARTS:
                raise ValueError(f"unknown rig part {item!r}; parts are {PARTS}")
            a, b = getattr(self, part), getattr(other, part)
            names = [f.name for f in fields(a)]
            if only and only not in names:
                raise ValueError(f"unknown rig field {item!r}; {part} has {names}")
            for name in [only] if only else names:
                va, vb = getattr(a, name), getattr(b, name)
                same = math.isclose(va, vb, rel_tol=1e-9) if isinstance(va, float) else va == vb
                if not same:
                    out.append((f"{part}.{name}", va, vb))
        return out

    def check(self, stored: Rig, *, what: str, parts: Iterable[str] = PARTS) -> None:
        """Refuse ``stored`` (the rig an artifact was made for) when it differs from this rig.

        Parameters
        ----------
        stored : Rig
            The artifact's rig.
        what : str
            Names the artifact in the message (``"force model runs/m"``).
        parts : iterable of str
            Which parts (``"limits"``) or fields (``"timing.emg_fs_hz"``) must agree: a force
            model needs its rates, a controller its cycle and limits, ...

        Raises
        ------
        RigMismatch
            Naming every differing field with the artifact's and this run's value.
        """
        diff = self.differences(stored, parts)
        if diff:
            detail = "; ".join(f"{k}: {what} {_show(b)} vs this rig {_show(a)}" for k, a, b in diff)
            raise RigMismatch(f"{what} was made for another rig ({detail}); refusing to use it")


def _show(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else repr(v)


def stored_rig(d: Any, *, what: str, default: Rig | None = None) -> Rig:
    """The rig stored in an artifact (``d`` from its JSON), or ``default`` for an old artifact.

    ``d`` None (written before rigs were stored): returns ``default`` (the default
    :class:`Rig` when None) with a :class:`RigNotice` warning naming ``what``. An invalid stored
    rig is refused with a ``ValueError`` naming ``what``.
    """
    if d is None:
        rig = default if default is not None else Rig()
        warnings.warn(
            f"{what} stores no rig (written before rigs were stored); assuming {rig.describe()}",
            RigNotice,
            stacklevel=2,
        )
        return rig
    if isinstance(d, str):
        try:
            d = json.loads(d)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{what}: stored rig is not valid JSON ({exc})") from exc
    try:
        return Rig.from_dict(d)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what}: invalid stored rig ({exc})") from exc


def _describe(rig: Rig) -> str:
    """One line naming every field of ``rig`` (notices, logs)."""
    t, lim, p = rig.timing, rig.limits, rig.participant
    return (
        f"EMG {t.emg_fs_hz:g} Hz, angles {t.angle_fs_hz:g} Hz, model {t.model_rate_hz:g} Hz, cycle "
        f"{t.control_cycle_s:g} s, physics {t.physics_step_s:g} s; v_max {lim.v_max_m_s:g} m/s, stop "
        f"{lim.f_stop_n:g} N, watchdog {lim.watchdog_cycles} cycles; participant {p.seed} ({p.arm} arm, "
        f"session {p.session})"
    )

