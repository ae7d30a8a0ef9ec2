"""The sweep config: a TOML file parsed once, at the edge, into a validated, frozen :class:`SweepSpec`.

Layout (every table but ``[sweep]`` and ``[[participants]]`` optional; ``[force]`` and/or
``[control]`` must be present)::

    [sweep]
    name = "small"                 # free text, shown in the tables
    seeds = [0, 1]                 # training seeds of force models and controllers

    [[participants]]               # one entry per participant, or `seeds = [...]` for several
    seeds = [1, 2]                 # simulated participant seeds (or `seed = 1`)
    arm = "light"                  # arm backend (myocollab.sim.participant.available_arms())
    protocol = "workstation"       # calibration protocol: workstation | free_guiding

    [sessions]
    calibration_s = 60.0           # calibration session (session 1), s
    test_s = 30.0                  # held-out test session (session 2), s

    [force]
    models = ["fos", "lstm"]       # myocollab.force.MODEL_NAMES
    epochs = 8                     # epoch cap of the neural models (default: each model's own)
    [force.hyperparameters.lstm]   # per-model extra hyperparameters (checked by building the model)
    hidden_size = 32

    [control]
    controllers = ["ADC"]          # myocollab.control.registry.CONTROLLER_ORDER
    force_paths = ["true"]         # true | estimated
    budget = "smoke"               # smoke | quick | full
    trials = 4                     # evaluation trials per controller cell
    force_model = "aga-tgnn"       # the model in the loop on the estimated path (must be in force.models)

    [resources]                    # what each cell asks of an executor (Ray: per task)
    cpus_per_cell = 1
    memory_mb_per_cell = 1500
    max_retries = 2                # re-runs of a cell whose worker died

Any key not listed here, an unknown model, controller, arm or protocol, an empty axis or a
duplicated participant raises :class:`SweepConfigError` naming the file and the field, before
anything runs.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "FORCE_PATHS",
    "ControlSpec",
    "ForceSpec",
    "ParticipantSpec",
    "ResourceSpec",
    "SessionSpec",
    "SweepConfigError",
    "SweepSpec",
    "load_sweep_config",
    "parse_sweep_config",
]

#: What a controller cell sees as the operator force.
FORCE_PATHS: tuple[str, ...] = ("true", "estimated")
#: Calibration and test sessions of every participant (the environment's electrodes are session 1's).
CALIBRATION_SESSION = 1
TEST_SESSION = 2


class SweepConfigError(ValueError):
    """A sweep config that cannot run; the message names the file and the field."""


@dataclass(frozen=True)
class ParticipantSpec:
    """One simulated participant: seed, arm backend, calibration protocol."""

    seed: int
    arm: str = "light"
    protocol: str = "workstation"

    @property
    def label(self) -> str:
        """``p<seed>`` plus the arm and protocol when they are not the defaults (folder-safe)."""
        parts = [f"p{self.seed}"]
        if self.arm != "light":
            parts.append(self.arm)
        if self.protocol != "workstation":
            parts.append(self.protocol)
        return "-".join(parts)

    def to_dict(self) -> dict[str, Any]:
        return {"seed": self.seed, "arm": self.arm, "protocol": self.protocol}


@dataclass(frozen=True)
class SessionSpec:
    """Lengths of each participant's calibration and test sessions, s."""

    calibration_s: float = 60.0
    test_s: float = 30.0


@dataclass(frozen=True)
class ForceSpec:
    """Force models calibrated and evaluated per participant and seed.

    ``hyperparameters`` is a tuple of ``(model, ((key, value), ...))`` so the spec stays frozen;
    :meth:`hp` gives one model's as a dict.
    """

    models: tuple[str, ...]
    epochs: int | None = None
    hyperparameters: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()

    def hp(self, model: str) -> dict[str, Any]:
        """Extra hyperparameters of ``model`` (empty when none were given)."""
        for name, items in self.hyperparameters:
            if name == model:
                return dict(items)
        return {}


@dataclass(frozen=True)
class ControlSpec:
    """Controllers trained and evaluated per participant, seed and force path."""

    controllers: tuple[str, ...]
    force_paths: tuple[str, ...] = ("true",)
    budget: str = "smoke"
    trials: int = 4
    force_model: str = "aga-tgnn"


@dataclass(frozen=True)
class ResourceSpec:
    """Per-cell resource request and retry budget."""

    cpus_per_cell: float = 1.0
    memory_mb_per_cell: int = 1500
    max_retries: int = 2


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (see the module docstring for the TOML layout)."""

    name: str
    seeds: tuple[int, ...]
    participants: tuple[ParticipantSpec, ...]
    sessions: SessionSpec = field(default_factory=SessionSpec)
    force: ForceSpec | None = None
    control: ControlSpec | None = None
    resources: ResourceSpec = field(default_factory=ResourceSpec)
    source: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the normalised config, written beside the results)."""
        out: dict[str, Any] = {
            "name": self.name,
            "seeds": list(self.seeds),
            "participants": [p.to_dict() for p in self.participants],
            "sessions": {"calibration_s": self.sessions.calibration_s, "test_s": self.sessions.test_s},
            "resources": {"cpus_per_cell": self.resources.cpus_per_cell,
                          "memory_mb_per_cell": self.resources.memory_mb_per_cell,
                          "max_retries": self.resources.max_retries},
        }
        if self.force is not None:
            out["force"] = {"models": list(self.force.models), "epochs": self.force.epochs,
                            "hyperparameters": {m: dict(items) for m, items in self.force.hyperparameters}}
        if self.control is not None:
            c = self.control
            out["control"] = {"controllers": list(c.controllers), "force_paths": list(c.force_paths),
                              "budget": c.budget, "trials": c.trials, "force_model": c.force_model}
        return out


# ---------------------------------------------------------------------------- parsing
_TOP = {"sweep", "participants", "sessions", "force", "control", "resources"}
_KEYS: dict[str, set[str]] = {
    "sweep": {"name", "seeds"},
    "participants": {"seed", "seeds", "arm", "protocol"},
    "sessions": {"calibration_s", "test_s"},
    "force": {"models", "epochs", "hyperparameters"},
    "control": {"controllers", "force_paths", "budget", "trials", "force_model"},
    "resources": {"cpus_per_cell", "memory_mb_per_cell", "max_retries"},
}


class _Checker:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, fieldname: str, message: str) -> SweepConfigError:
        return SweepConfigError(f"{self.source}: field '{fieldname}': {message}")

    def table(self, doc: Mapping[str, Any], name: str, *, required: bool = False) -> dict[str, Any] | None:
        if name not in doc:
            if required:
                raise self.fail(name, "missing table")
            return None
        value = doc[name]
        if not isinstance(value, dict):
            raise self.fail(name, f"must be a table, got {type(value).__name__}")
        self.keys(value, name, _KEYS[name])
        return value

    def keys(self, table: Mapping[str, Any], where: str, allowed: set[str]) -> None:
        for key in table:
            if key not in allowed:
                name = f"{where}.{key}" if where else str(key)
                raise self.fail(name, f"unknown key; allowed: {', '.join(sorted(allowed))}")

    def integer(self, value: Any, fieldname: str, minimum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(fieldname, f"must be an integer, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.fail(fieldname, f"must be >= {minimum}, got {value}")
        return int(value)

    def number(self, value: Any, fieldname: str, *, positive: bool = True) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(float(value)):
            raise self.fail(fieldname, f"must be a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.fail(fieldname, f"must be > 0, got {value}")
        return float(value)

    def string(self, value: Any, fieldname: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(fieldname, f"must be a non-empty string, got {value!r}")
        return value.strip()

    def axis(self, value: Any, fieldname: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(fieldname, f"must be a list, got {value!r}")
        if not value:
            raise self.fail(fieldname, "empty axis: give at least one value")
        if len(set(map(repr, value))) != len(value):
            raise self.fail(fieldname, f"repeated values in {value!r}")
        return value

    def choice(self, value: Any, fieldname: str, choices: tuple[str, ...], what: str) -> str:
        s = self.string(value, fieldname)
        if s not in choices:
            raise self.fail(fieldname, f"unknown {what} {s!r}; choose from {', '.join(choices)}")
        return s


def parse_sweep_config(doc: Mapping[str, Any], source: str = "<sweep config>") -> SweepSpec:
    """Validate a parsed TOML document into a :class:`SweepSpec`.

    Raises
    ------
    SweepConfigError
        The first problem found, naming ``source`` and the field (``force.models[1]``, ...).
    """
    from myocollab.control.registry import BUDGETS, CONTROLLER_ORDER
    from myocollab.force import MODEL_NAMES, make_estimator
    from myocollab.sim.participant import available_arms
    from myocollab.sim.participant.protocol import PROTOCOLS

    ck = _Checker(source)
    ck.keys(doc, "", _TOP)
    sweep = ck.table(doc, "sweep", required=True)
    assert sweep is not None
    name = ck.string(sweep.get("name", Path(source).stem or "sweep"), "sweep.name")
    if "seeds" not in sweep:
        raise ck.fail("sweep.seeds", "missing; give the training seeds, e.g. seeds = [0, 1]")
    seeds = tuple(ck.integer(s, f"sweep.seeds[{i}]", 0) for i, s in enumerate(ck.axis(sweep["seeds"], "sweep.seeds")))

    # participants
    raw_parts = doc.get("participants")
    if raw_parts is None:
        raise ck.fail("participants", "missing; add [[participants]] with seed = N or seeds = [...]")
    if not isinstance(raw_parts, list):
        raise ck.fail("participants", "must be an array of tables ([[participants]])")
    if not raw_parts:
        raise ck.fail("participants", "empty axis: give at least one participant")
    arms, participants = available_arms(), []
    for i, entry in enumerate(raw_parts):
        where = f"participants[{i}]"
        if not isinstance(entry, dict):
            raise ck.fail(where, "must be a table")
        ck.keys(entry, where, _KEYS["participants"])
        if ("seed" in entry) == ("seeds" in entry):
            raise ck.fail(where, "give exactly one of 'seed' or 'seeds'")
        pseeds = ([ck.integer(entry["seed"], f"{where}.seed", 0)] if "seed" in entry else
                  [ck.integer(s, f"{where}.seeds[{j}]", 0) for j, s in enumerate(ck.axis(entry["seeds"], f"{where}.seeds"))])
        arm = ck.choice(entry.get("arm", "light"), f"{where}.arm", arms, "arm backend")
        protocol = ck.choice(entry.get("protocol", "workstation"), f"{where}.protocol", PROTOCOLS, "protocol")
        for ps in pseeds:
            p = ParticipantSpec(ps, arm, protocol)
            if p in participants:
                raise ck.fail(where, f"participant seed {ps} (arm {arm}, protocol {protocol}) is listed twice")
            participants.append(p)

    sessions = SessionSpec()
    stab = ck.table(doc, "sessions")
    if stab is not None:
        sessions = SessionSpec(
            calibration_s=ck.number(stab.get("calibration_s", sessions.calibration_s), "sessions.calibration_s"),
            test_s=ck.number(stab.get("test_s", sessions.test_s), "sessions.test_s"),
        )

    force: ForceSpec | None = None
    ftab = ck.table(doc, "force")
    if ftab is not None:
        if "models" not in ftab:
            raise ck.fail("force.models", "missing; e.g. models = [\"fos\", \"lstm\"]")
        models = tuple(ck.choice(m, f"force.models[{i}]", MODEL_NAMES, "force model")
                       for i, m in enumerate(ck.axis(ftab["models"], "force.models")))
        epochs = None if "epochs" not in ftab else ck.integer(ftab["epochs"], "force.epochs", 1)
        hps: list[tuple[str, tuple[tuple[str, Any], ...]]] = []
        raw_hp = ftab.get("hyperparameters", {})
        if not isinstance(raw_hp, dict):
            raise ck.fail("force.hyperparameters", "must be a table of per-model tables")
        for model, params in raw_hp.items():
            where = f"force.hyperparameters.{model}"
            if model not in models:
                raise ck.fail(where, f"model {model!r} is not in force.models {list(models)}")
            if not isinstance(params, dict):
                raise ck.fail(where, "must be a table of hyperparameters")
            if "seed" in params or "epochs" in params:
                raise ck.fail(where, "'seed' comes from sweep.seeds and 'epochs' from force.epochs")
            try:
                make_estimator(model, **params)
            except (TypeError, ValueError) as exc:
                raise ck.fail(where, str(exc)) from exc
            hps.append((model, tuple(sorted(params.items()))))
        force = ForceSpec(models, epochs, tuple(sorted(hps)))

    control: ControlSpec | None = None
    ctab = ck.table(doc, "control")
    if ctab is not None:
        if "controllers" not in ctab:
            raise ck.fail("control.controllers", "missing; e.g. controllers = [\"ADC\"]")
        ctrls = tuple(ck.choice(c, f"control.controllers[{i}]", CONTROLLER_ORDER, "controller")
                      for i, c in enumerate(ck.axis(ctab["controllers"], "control.controllers")))
        paths = tuple(ck.choice(p, f"control.force_paths[{i}]", FORCE_PATHS, "force path")
                      for i, p in enumerate(ck.axis(ctab.get("force_paths", ["true"]), "control.force_paths")))
        budget = ck.choice(ctab.get("budget", "smoke"), "control.budget", tuple(BUDGETS), "budget")
        trials = ck.integer(ctab.get("trials", 4), "control.trials", 1)
        fmodel = ck.choice(ctab.get("force_model", "aga-tgnn"), "control.force_model", MODEL_NAMES, "force model")
        if "estimated" in paths and (force is None or fmodel not in force.models):
            raise ck.fail("control.force_model", f"the estimated force path needs {fmodel!r} in force.models "
                          f"(now {list(force.models) if force else []})")
        control = ControlSpec(ctrls, paths, budget, trials, fmodel)

    if force is None and control is None:
        raise ck.fail("force", "nothing to run: give [force] models and/or [control] controllers")

    resources = ResourceSpec()
    rtab = ck.table(doc, "resources")
    if rtab is not None:
        resources = ResourceSpec(
            cpus_per_cell=ck.number(rtab.get("cpus_per_cell", resources.cpus_per_cell), "resources.cpus_per_cell"),
            memory_mb_per_cell=ck.integer(rtab.get("memory_mb_per_cell", resources.memory_mb_per_cell),
                                          "resources.memory_mb_per_cell", 1),
            max_retries=ck.integer(rtab.get("max_retries", resources.max_retries), "resources.max_retries", 0),
        )
    return SweepSpec(name, seeds, tuple(participants), sessions, force, control, resources, source)


def load_sweep_config(path: str | Path) -> SweepSpec:
    """Read and validate the sweep config at ``path`` (TOML).

    Raises
    ------
    SweepConfigError
        Unreadable file, invalid TOML (with its line) or an invalid field.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepConfigError(f"{p}: cannot read the sweep config ({exc.strerror or exc})") from exc
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepConfigError(f"{p}: not valid TOML: {exc}") from exc
    return parse_sweep_config(doc, str(p))
