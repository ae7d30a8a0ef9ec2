"""One mechanism for a per-cycle filter of the force a controller sees (issue 12 deviations).

A *force filter* is any object with

* ``initial_state()``: its memory at the start of a trial / episode, and
* ``step(force (3,) N, dforce (3,) N, state) -> (force' (3,) N, dforce' (3,) N, state')``: one
  control cycle; ``dforce'`` stays the per-cycle difference of ``force'``.

:class:`FilteredController` puts one in front of any controller (``act(force, dforce)``,
``reset()``); :class:`FilteredObservation` applies the same ``step`` to a Gymnasium env's
observation (force and dforce slices of its ``obs_layout``), so a learner trained through it sees
exactly what the controller wrapper gives its inner controller; :func:`filtered_env_factory` wraps
an :data:`~myocollab.interfaces.EnvFactory`. The descent deadband
(:mod:`myocollab.control.deadband`) and the force low-pass (:mod:`myocollab.control.lowpass`) are
the two filters.
"""

from __future__ import annotations

from typing import Any, Protocol

import gymnasium as gym
import numpy as np

__all__ = ["FilteredController", "FilteredObservation", "ForceFilter", "filtered_env_factory"]


class ForceFilter(Protocol):
    """A per-cycle filter of ``(force, dforce)`` with explicit memory (see the module docstring)."""

    def initial_state(self) -> Any:
        """The filter's memory at the start of a trial."""
        ...

    def step(self, force: np.ndarray, dforce: np.ndarray, state: Any) -> tuple[np.ndarray, np.ndarray, Any]:
        """One cycle: ``(force' (3,) N, dforce' (3,) N, new state)``."""
        ...


class FilteredController:
    """``inner`` seeing the force through ``filt`` (``act(force, dforce)`` -> velocity (3,) m/s).

    Parameters
    ----------
    inner : controller
        Any object with ``act(force (3,) N, dforce (3,) N)`` and ``reset()``.
    filt : ForceFilter
    """

    def __init__(self, inner: Any, filt: ForceFilter) -> None:
        self.inner = inner
        self.filt = filt
        self._state = filt.initial_state()

    def reset(self) -> None:
        """Reset the wrapped controller and the filter's memory (start of a trial)."""
        self.inner.reset()
        self._state = self.filt.initial_state()

    def act(self, force: np.ndarray, dforce: np.ndarray) -> np.ndarray:
        """Velocity command (3,) m/s of ``inner`` on the filtered force and its per-cycle difference."""
        g, dg, self._state = self.filt.step(force, dforce, self._state)
        return np.asarray(self.inner.act(g, dg))

    def __getattr__(self, name: str) -> Any:  # counters such as nonfinite_commands_ of the wrapped controller
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


class FilteredObservation(gym.ObservationWrapper):
    """A Gymnasium env whose observation's force and dforce slices went through ``filt``.

    The slices are those of the env's ``obs_layout`` (:class:`myocollab.interfaces.ObsLayout`;
    the default layout when the env has none); every other element passes unchanged. The
    filter's memory is cleared at ``reset``, so an episode sees exactly the ``(force, dforce)``
    that :class:`FilteredController` gives its inner controller on the same trial.

    Parameters
    ----------
    env : gymnasium.Env
        An env with the ``myocollab/CollabAssembly-v0`` observation contract.
    filt : ForceFilter
    """

    def __init__(self, env: Any, filt: ForceFilter) -> None:
        from myocollab.interfaces import OBS_LAYOUT

        super().__init__(env)
        self.filt = filt
        self.layout = getattr(env.unwrapped, "obs_layout", OBS_LAYOUT)
        self._state = filt.initial_state()

    def reset(self, **kwargs: Any) -> Any:
        """Reset the env and the filter's memory (start of an episode)."""
        self._state = self.filt.initial_state()
        return super().reset(**kwargs)

    def observation(self, observation: Any) -> np.ndarray:
        """The observation with ``force`` and ``dforce`` filtered (same shape and dtype)."""
        obs = np.array(observation, copy=True)
        f, df = self.layout.split(obs)
        g, dg, self._state = self.filt.step(f, df, self._state)
        obs[self.layout.FORCE] = g
        obs[self.layout.DFORCE] = dg
        return obs


def filtered_env_factory(env_factory: Any, filt: ForceFilter, wrapper: type[FilteredObservation] = FilteredObservation) -> Any:
    """An :data:`~myocollab.interfaces.EnvFactory` whose envs are ``env_factory``'s wrapped in ``wrapper(env, filt)``."""

    def make(mode: str) -> Any:
        return wrapper(env_factory(mode), filt)

    return make
