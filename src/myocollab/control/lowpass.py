"""Causal low-pass of the force a controller sees: a documented control-path deviation (issue 12).

Not in the paper. On the estimated-force path the force model's estimate near the hole has a
cycle-to-cycle scatter of 1-2 N on top of its bias (``docs/results/force_estimated_path.md``),
which ADC (Eq. 28) and the actor-critic policy turn into lateral velocity. The task moves at
<= 0.02 m/s, so a short lag may be affordable. This module smooths the force with a first-order
(exponential) low-pass, one step per control cycle of ``cycle_s``:

    alpha  = 1 - exp(-cycle_s / tau_s)
    G[t]   = G[t-1] + alpha * (F[t] - G[t-1])           (filtered axes; others: G[t] = F[t])
    dG[t]  = G[t] - G[t-1]                              (filtered axes; others: dG[t] = dF[t])

``G[-1]`` is the input force implied before the first cycle, ``F[0] - dF[0]`` (zero for a trial
that starts from rest), so a trial starts without a jump. White noise of s.d. sigma leaves with
s.d. ``sigma * sqrt(alpha / (2 - alpha))``; a ramp is delayed by about ``tau_s``. A non-finite force
passes unchanged and leaves the filter's memory untouched (the environment's safety rule sees it).

:class:`LowPassController` wraps any controller (``act(force, dforce)``, ``reset()``);
:class:`LowPassObservation` applies the same rule (:func:`lowpass_step`) to a training env's
observation. With the descent deadband (:mod:`myocollab.control.deadband`) as well, the low-pass
comes first: ``LowPassController(DeadbandController(inner, ...), ...)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from myocollab.config import CONTROL_CYCLE_S
from myocollab.control.force_filter import FilteredController, FilteredObservation, filtered_env_factory

__all__ = ["LOWPASS_AXES", "ForceLowPass", "LowPassController", "LowPassObservation", "lowpass_env_factory", "lowpass_step"]

#: Axis sets the filter can act on: all three, or only the lateral (x, y) ones.
LOWPASS_AXES: dict[str, tuple[int, ...]] = {"xyz": (0, 1, 2), "xy": (0, 1)}


@dataclass(frozen=True)
class ForceLowPass:
    """First-order low-pass of the controller's force input (see the module docstring).

    Attributes
    ----------
    tau_s : float
        Time constant, s (> 0).
    cycle_s : float
        Control cycle, s (> 0): one filter step per cycle.
    axes : {"xyz", "xy"}
        Axes filtered; the others pass unchanged.
    """

    tau_s: float
    cycle_s: float = CONTROL_CYCLE_S
    axes: str = "xyz"

    def __post_init__(self) -> None:
        for name in ("tau_s", "cycle_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"ForceLowPass.{name} must be a finite number > 0, got {v!r}")
        if self.axes not in LOWPASS_AXES:
            raise ValueError(f"ForceLowPass.axes must be one of {list(LOWPASS_AXES)}, got {self.axes!r}")

    @cached_property
    def alpha(self) -> float:
        """Per-cycle smoothing factor ``1 - exp(-cycle_s / tau_s)``, in (0, 1) (computed once)."""
        return 1.0 - math.exp(-self.cycle_s / self.tau_s)

    @cached_property
    def mask(self) -> np.ndarray:
        """Boolean (3,), read-only: which axes are filtered (computed once, not every control cycle)."""
        m = np.zeros(3, dtype=bool)
        m[list(LOWPASS_AXES[self.axes])] = True
        m.flags.writeable = False
        return m

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly fields (result metadata)."""
        return {"tau_s": float(self.tau_s), "cycle_s": float(self.cycle_s), "axes": self.axes}

    def initial_state(self) -> None:
        """The filter's memory at the start of a trial: none yet (the first cycle uses ``F - dF``)."""
        return None

    def step(
        self, force: np.ndarray, dforce: np.ndarray, state: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """One cycle (:func:`lowpass_step`); the :class:`~myocollab.control.force_filter.ForceFilter` protocol."""
        return lowpass_step(self, force, dforce, state)


def lowpass_step(
    lp: ForceLowPass, force: np.ndarray, dforce: np.ndarray, last: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """One cycle of the filter: ``(G, dG, memory)``, G and dG (3,) N.

    ``last`` is the previous cycle's ``G`` (``None`` at the start of a trial: then
    ``F - dF``). The returned memory is the new ``G`` (``last`` unchanged for a non-finite
    input, which passes through as it came). The one definition, used by
    :class:`LowPassController` and :class:`LowPassObservation` through :meth:`ForceLowPass.step`.
    """
    f = np.asarray(force, dtype=np.float64).reshape(3)
    df = np.asarray(dforce, dtype=np.float64).reshape(3)
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(df))):
        return f.copy(), df.copy(), last  # never hide a NaN; the env's safety rule handles it
    prev = f - df if last is None else last
    m = lp.mask
    g = f.copy()
    g[m] = prev[m] + lp.alpha * (f[m] - prev[m])
    dg = df.copy()
    dg[m] = g[m] - prev[m]
    return g, dg, g


class LowPassController(FilteredController):
    """``inner`` seeing the force through ``lowpass`` (``act(force, dforce)`` -> velocity (3,) m/s).

    :class:`~myocollab.control.force_filter.FilteredController` with a :class:`ForceLowPass`.

    Parameters
    ----------
    inner : controller
        Any object with ``act(force (3,) N, dforce (3,) N)`` and ``reset()``.
    lowpass : ForceLowPass
    """

    def __init__(self, inner: Any, lowpass: ForceLowPass) -> None:
        super().__init__(inner, lowpass)
        self.lowpass = lowpass


class LowPassObservation(FilteredObservation):
    """A Gymnasium env whose observation's force and dforce slices went through ``lowpass``.

    :class:`~myocollab.control.force_filter.FilteredObservation` with a :class:`ForceLowPass`:
    an episode sees exactly the ``(force, dforce)`` that :class:`LowPassController` gives its
    inner controller on that trial.
    """

    def __init__(self, env: Any, lowpass: ForceLowPass) -> None:
        super().__init__(env, lowpass)
        self.lowpass = lowpass


def lowpass_env_factory(env_factory: Any, lowpass: ForceLowPass) -> Any:
    """An :data:`~myocollab.interfaces.EnvFactory` whose envs are ``env_factory``'s wrapped in :class:`LowPassObservation`."""
    return filtered_env_factory(env_factory, lowpass, LowPassObservation)
