"""Registry of arm backends: ``register_arm(name, factory)`` / ``make_arm(name, rng)``.

``"light"`` (the 4-DoF model of ``light_arm``) is always available. The myo-sim myoArm
backend registers ``"myoarm"`` from ``myocollab.sim.participant.myoarm``; :func:`make_arm`
imports that module on first use of the name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from myocollab.sim.participant.base import ArmModel
from myocollab.sim.participant.light_arm import make_light_arm

#: A factory draws one participant's arm from a seeded generator.
ArmFactory = Callable[[np.random.Generator], ArmModel]

_REGISTRY: dict[str, ArmFactory] = {}

#: Backends whose module registers them on import (name -> module).
_LAZY: dict[str, str] = {
    "myoarm": "myocollab.sim.participant.myoarm",
    "myoarm+bra+trilat": "myocollab.sim.participant.myoarm",  # eight electrodes (issue 12)
}


def register_arm(name: str, factory: ArmFactory) -> None:
    """Make ``factory`` available as ``make_arm(name, rng)`` (re-registering replaces)."""
    if not name or not isinstance(name, str):
        raise ValueError(f"arm backend name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise TypeError(f"arm backend factory for {name!r} must be callable")
    _REGISTRY[name] = factory


def available_arms() -> tuple[str, ...]:
    """Names that :func:`make_arm` accepts (lazy backends included, importable or not)."""
    return tuple(sorted(set(_REGISTRY) | set(_LAZY)))


def make_arm(name: str, rng: np.random.Generator) -> ArmModel:
    """Build the arm backend ``name`` for one participant drawn from ``rng``.

    Raises
    ------
    ValueError
        Unknown name, or a lazy backend whose module failed to import or did not register.
    """
    if name not in _REGISTRY and name in _LAZY:
        try:
            importlib.import_module(_LAZY[name])
        except ImportError as exc:
            raise ValueError(f"arm backend {name!r} is not available: importing {_LAZY[name]} failed ({exc})") from exc
    if name not in _REGISTRY:
        raise ValueError(f"unknown arm backend {name!r}; available: {', '.join(available_arms())}")
    arm = _REGISTRY[name](rng)
    if not isinstance(arm, ArmModel):
        raise TypeError(f"arm backend {name!r} returned {type(arm).__name__}, which does not implement ArmModel")
    return arm


register_arm("light", make_light_arm)
