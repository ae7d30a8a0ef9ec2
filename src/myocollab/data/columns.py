"""Which file column plays which role: :class:`ColumnMap`.

The CSV contract names its columns ``t, emg1..emgC, elbow, shoulder_x, shoulder_y, shoulder_z,
fx, fy, fz``. Files from elsewhere use their own names; a :class:`ColumnMap` says which column
is the time, which are EMG channels, angles and force. It can be written on the command line
(:meth:`ColumnMap.parse`) or kept in a JSON file (:meth:`ColumnMap.from_json`).

Mapping syntax (``--columns``)::

    role=value[,role=value...]

* roles: ``t`` (alias ``time``), ``emg``, ``angles``, ``force``, ``fs_hz`` (alias ``fs``);
* a list of columns is separated by ``;``: ``emg=ch1;ch2;ch3``;
* a numbered range expands: ``emg=ch1..ch8`` is ``ch1;ch2;...;ch8`` (same prefix both ends,
  or the prefix only on the left: ``ch1..8``);
* an empty value means absent: ``angles=`` (no angles), ``t=`` (no time column: then
  ``fs_hz`` must be given and the clock is ``arange(n) / fs_hz``);
* roles not named are absent, except ``t`` which defaults to ``t``; ``emg`` is required;
* column names are matched exactly (case and spaces count); names containing ``,``, ``;``
  or ``=`` cannot be written in this syntax, use the JSON form.

Example: ``t=time,emg=ch1;ch2;ch3,angles=,force=Fz``.

JSON form: ``{"t": "time", "emg": ["ch1", "ch2"], "angles": [], "force": ["Fz"], "fs_hz": null}``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from myocollab.config import ANGLE_NAMES, FORCE_NAMES

_ROLE_ALIASES = {"t": "t", "time": "t", "emg": "emg", "angles": "angles", "angle": "angles",
                 "force": "force", "forces": "force", "fs_hz": "fs_hz", "fs": "fs_hz"}
_RANGE = re.compile(r"^(?P<p1>.*?)(?P<a>\d+)\.\.(?P<p2>.*?)(?P<b>\d+)$")
_EMG_CONTRACT = re.compile(r"^emg(\d+)$")


def _expand(token: str) -> list[str]:
    m = _RANGE.match(token)
    if not m:
        return [token]
    p1, p2 = m["p1"], m["p2"]
    if p2 and p2 != p1:
        raise ValueError(f"column range '{token}': both ends must share the prefix '{p1}'")
    a, b = int(m["a"]), int(m["b"])
    if b < a:
        raise ValueError(f"column range '{token}' runs backwards")
    if b - a > 4096:
        raise ValueError(f"column range '{token}' is implausibly long")
    return [f"{p1}{k}" for k in range(a, b + 1)]


@dataclass(frozen=True)
class ColumnMap:
    """Roles of file columns.

    Attributes
    ----------
    t : str or None
        Time column (s). None: the file has no time column and ``fs_hz`` gives the clock.
    emg : tuple of str
        EMG channel columns, in channel order (at least one).
    angles : tuple of str
        Joint-angle columns (deg); empty when absent.
    force : tuple of str
        Force columns (N); empty when absent.
    fs_hz : float or None
        Sample rate override, Hz. Required when ``t`` is None; when a time column exists it is
        used instead of the rate inferred from it (the time column is still validated).
    """

    t: str | None = "t"
    emg: tuple[str, ...] = tuple(f"emg{i}" for i in range(1, 7))
    angles: tuple[str, ...] = ANGLE_NAMES
    force: tuple[str, ...] = FORCE_NAMES
    fs_hz: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "emg", tuple(self.emg))
        object.__setattr__(self, "angles", tuple(self.angles))
        object.__setattr__(self, "force", tuple(self.force))
        if self.t == "":
            object.__setattr__(self, "t", None)
        if not self.emg:
            raise ValueError("ColumnMap.emg must name at least one EMG column")
        if self.fs_hz is not None and not self.fs_hz > 0:
            raise ValueError(f"ColumnMap.fs_hz must be > 0, got {self.fs_hz}")
        if self.t is None and self.fs_hz is None:
            raise ValueError("ColumnMap: without a time column (t=) the sample rate fs_hz must be given")
        seen: dict[str, str] = {}
        for role, cols in (("t", () if self.t is None else (self.t,)), ("emg", self.emg),
                           ("angles", self.angles), ("force", self.force)):
            for col in cols:
                if not col:
                    raise ValueError(f"ColumnMap.{role} contains an empty column name")
                if col in seen:
                    raise ValueError(f"ColumnMap: column '{col}' is mapped twice ({seen[col]} and {role})")
                seen[col] = role

    # ------------------------------------------------------------------ constructors
    @classmethod
    def default(cls, n_emg: int = 6) -> ColumnMap:
        """The CSV contract: ``t, emg1..emg{n_emg}, elbow, shoulder_x, shoulder_y, shoulder_z, fx, fy, fz``."""
        return cls(t="t", emg=tuple(f"emg{i}" for i in range(1, n_emg + 1)), angles=ANGLE_NAMES, force=FORCE_NAMES)

    @classmethod
    def parse(cls, spec: str) -> ColumnMap:
        """Build a map from the command-line syntax described in the module docstring.

        Raises
        ------
        ValueError
            Unknown role, repeated role, malformed pair or bad ``fs_hz``; the message quotes the
            offending part.
        """
        fields: dict[str, Any] = {"t": "t", "emg": (), "angles": (), "force": (), "fs_hz": None}
        named: set[str] = set()
        for part in (p.strip() for p in spec.split(",")):
            if not part:
                continue
            if "=" not in part:
                raise ValueError(f"--columns: '{part}' is not of the form role=value (roles: t, emg, angles, force, fs_hz)")
            key, _, value = part.partition("=")
            key, value = key.strip(), value.strip()
            role = _ROLE_ALIASES.get(key.lower())
            if role is None:
                raise ValueError(f"--columns: unknown role '{key}' (roles: t, emg, angles, force, fs_hz)")
            if role in named:
                raise ValueError(f"--columns: role '{role}' given twice")
            named.add(role)
            if role == "t":
                fields["t"] = value or None
            elif role == "fs_hz":
                try:
                    fields["fs_hz"] = float(value) if value else None
                except ValueError:
                    raise ValueError(f"--columns: fs_hz='{value}' is not a number") from None
            else:
                cols: list[str] = []
                for tok in (v.strip() for v in value.split(";")):
                    if tok:
                        cols += _expand(tok)
                fields[role] = tuple(cols)
        if "emg" not in named:
            raise ValueError("--columns: the emg role is required, e.g. emg=ch1;ch2")
        return cls(**fields)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ColumnMap:
        """From a dict with keys among ``t, emg, angles, force, fs_hz`` (lists of names)."""
        unknown = set(d) - {"t", "emg", "angles", "force", "fs_hz"}
        if unknown:
            raise ValueError(f"column map: unknown key(s) {sorted(unknown)} (keys: t, emg, angles, force, fs_hz)")

        def names(key: str) -> tuple[str, ...]:
            v = d.get(key, [])
            if v is None:
                return ()
            if isinstance(v, str):
                return (v,)
            if not isinstance(v, Sequence) or not all(isinstance(s, str) for s in v):
                raise ValueError(f"column map: '{key}' must be a list of column names")
            return tuple(v)

        t = d.get("t", "t")
        if t is not None and not isinstance(t, str):
            raise ValueError("column map: 't' must be a column name or null")
        fs = d.get("fs_hz")
        return cls(t=t, emg=names("emg"), angles=names("angles"), force=names("force"),
                   fs_hz=None if fs is None else float(fs))

    @classmethod
    def from_json(cls, path: str | Path) -> ColumnMap:
        """Read the JSON form (see module docstring) from ``path``."""
        p = Path(path)
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"{p}: cannot read column map: {e}") from e
        if not isinstance(d, dict):
            raise ValueError(f"{p}: a column map must be a JSON object")
        try:
            return cls.from_dict(d)
        except ValueError as e:
            raise ValueError(f"{p}: {e}") from e

    @classmethod
    def from_option(cls, value: str) -> ColumnMap:
        """A CLI option value: a path to a ``.json`` file, or the inline syntax."""
        if value.strip().lower().endswith(".json"):
            return cls.from_json(value.strip())
        return cls.parse(value)

    @classmethod
    def from_contract_header(cls, header: Sequence[str]) -> ColumnMap:
        """The map implied by a header that follows the CSV contract naming.

        ``t``; every ``emgK`` column (K = 1..C, all present); the canonical angle names and force
        names that are present. Raises ``ValueError`` naming what is missing or unexpected (the
        caller adds the file name).
        """
        cols = list(header)
        if "t" not in cols:
            raise ValueError("missing column 't' (the CSV contract's time column, s); "
                             "use --columns to map another time column or give fs_hz")
        emg_idx = sorted((int(m.group(1)), c) for c in cols if (m := _EMG_CONTRACT.match(c)))
        if not emg_idx:
            raise ValueError("no EMG columns (the contract names them emg1, emg2, ...); use --columns")
        numbers = [k for k, _ in emg_idx]
        expected = list(range(1, len(numbers) + 1))
        if numbers != expected:
            missing = sorted(set(range(1, max(numbers) + 1)) - set(numbers))
            raise ValueError(f"missing EMG column(s) {', '.join(f'emg{k}' for k in missing)} "
                             f"(channels must be numbered emg1..emgC)")
        emg = tuple(c for _, c in emg_idx)
        angles = tuple(a for a in ANGLE_NAMES if a in cols)
        force = tuple(f for f in FORCE_NAMES if f in cols)
        if angles and len(angles) != len(ANGLE_NAMES):
            missing_a = [a for a in ANGLE_NAMES if a not in cols]
            raise ValueError(f"missing angle column(s) {', '.join(missing_a)} (give all four or none; "
                             f"use --columns for another angle set)")
        if force and len(force) != len(FORCE_NAMES):
            missing_f = [f for f in FORCE_NAMES if f not in cols]
            raise ValueError(f"missing force column(s) {', '.join(missing_f)} (give fx, fy, fz or none; "
                             f"use --columns for another force set)")
        return cls(t="t", emg=emg, angles=angles, force=force)

    @classmethod
    def for_names(cls, emg: Sequence[str], angles: Sequence[str] = (), force: Sequence[str] = ()) -> ColumnMap:
        """The map of a file written with these names and a ``t`` column."""
        return cls(t="t", emg=tuple(emg), angles=tuple(angles), force=tuple(force))

    # ------------------------------------------------------------------ use
    @property
    def columns(self) -> tuple[str, ...]:
        """All mapped columns in role order (t first when present)."""
        return (() if self.t is None else (self.t,)) + self.emg + self.angles + self.force

    def to_spec(self) -> str:
        """The inline syntax that :meth:`parse` turns back into this map."""
        parts = [f"t={self.t or ''}", "emg=" + ";".join(self.emg), "angles=" + ";".join(self.angles),
                 "force=" + ";".join(self.force)]
        if self.fs_hz is not None:
            parts.append(f"fs_hz={self.fs_hz!r}")
        return ",".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form."""
        return {"t": self.t, "emg": list(self.emg), "angles": list(self.angles), "force": list(self.force),
                "fs_hz": self.fs_hz}

    def is_contract(self) -> bool:
        """True when a file with these columns is read back by the contract header rules."""
        try:
            return ColumnMap.from_contract_header(self.columns) == ColumnMap.for_names(self.emg, self.angles, self.force)
        except ValueError:
            return False
