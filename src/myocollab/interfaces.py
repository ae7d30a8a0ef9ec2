"""The small protocols through which the stages plug into each other.

Kept in one module so that ``sim`` can accept a force estimator, and ``runtime`` a
controller and a robot, without importing ``force`` or ``control``. Every implementation
satisfies these structurally (no inheritance needed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

#: ``env_factory(mode)`` with mode ``"pretrain"`` or ``"assembly"`` returns a Gymnasium env with the
#: ``myocollab/CollabAssembly-v0`` contract (the controllers' training and evaluation worlds).
EnvFactory = Callable[[str], Any]


@runtime_checkable
class ForceSource(Protocol):
    """Turns streamed EMG (and angles) into the current hand-force estimate.

    Implemented by ``force.streaming.StreamingForceEstimator`` and, in tests, by oracles that
    return the true force.
    """

    def reset(self) -> None:
        """Forget all filter and recurrent state (start of a trial)."""

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        """Consume a chunk and return the newest estimate.

        Parameters
        ----------
        emg : ndarray, shape (m, C), mV
            The raw EMG samples that arrived since the last call (m >= 0).
        angles : ndarray, shape (m, A), degrees, or None
            Joint angles on the same clock as ``emg``.

        Returns
        -------
        ndarray, shape (K,), N
            The newest force estimate (K = 3 for the paper's setup).
        """
        ...


@runtime_checkable
class Controller(Protocol):
    """Maps the operator's force state to a robot velocity command (one call per control cycle)."""

    def reset(self) -> None:
        """Start of a trial."""

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Velocity command.

        Parameters
        ----------
        force_n : ndarray, shape (3,), N
            F_d[t] per axis.
        dforce_n : ndarray, shape (3,), N
            Delta F_d[t] = F_d[t] - F_d[t-1] per axis (per control cycle).

        Returns
        -------
        ndarray, shape (3,), m/s
            Requested velocity. The safety layer clamps it; controllers should still respect C1.
        """
        ...


class RobotState(NamedTuple):
    """What a robot reports each cycle (a named tuple: one is built every cycle, and a tuple
    costs a fraction of a frozen dataclass).

    Attributes
    ----------
    t_s : float
        Robot clock, s.
    position_m : ndarray, shape (3,), m
        End-effector position in the robot base frame.
    velocity_m_s : ndarray, shape (3,), m/s
        Achieved end-effector velocity.
    contact_force_n : ndarray, shape (3,), N
        Force between the tool and the environment (zeros when the robot has no sensor).
    stopped : bool
        True after :meth:`Robot.stop` until motion is re-enabled.
    """

    t_s: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    contact_force_n: np.ndarray
    stopped: bool = False


@runtime_checkable
class Robot(Protocol):
    """A velocity-controlled Cartesian robot (the MuJoCo end effector or a real driver)."""

    def send_velocity(self, velocity_m_s: np.ndarray) -> None:
        """Command an end-effector velocity, shape (3,), m/s, held until the next command."""

    def read_state(self) -> RobotState:
        """The newest state."""
        ...

    def stop(self) -> None:
        """Bring the robot to rest now; must always succeed and be idempotent."""


@dataclass(frozen=True)
class ObsLayout:
    """Named slices of the ``myocollab/CollabAssembly-v0`` observation (one definition for every consumer).

    The observation is ``[F, dF]`` (6,) N, with ``extra=True`` followed by ``[p, v]``:

    ========== ========= ======= ==================================================
    name       slice     unit    meaning
    ========== ========= ======= ==================================================
    force      ``0:3``   N       F_d[t], the force the controller sees, robot base frame
    dforce     ``3:6``   N       dF_d[t] = F_d[t] - F_d[t-1] (per control cycle)
    position   ``6:9``   m       peg tip relative to the hole's top centre (extra only)
    velocity   ``9:12``  m/s     achieved end-effector velocity (extra only)
    ========== ========= ======= ==================================================

    Every element is clipped to +-``limit`` (the observation space's bound). Read an observation
    with ``layout.force(obs)`` / ``layout.split(obs)``, never with positional indices.

    Attributes
    ----------
    extra : bool
        Whether ``position`` and ``velocity`` are present.
    limit : float
        Bound of every element of the observation space.
    """

    extra: bool = False
    limit: float = 200.0

    FORCE = slice(0, 3)
    DFORCE = slice(3, 6)
    POSITION = slice(6, 9)
    VELOCITY = slice(9, 12)

    @property
    def names(self) -> tuple[str, ...]:
        """Field names in order."""
        return ("force", "dforce", "position", "velocity") if self.extra else ("force", "dforce")

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return 3 * len(self.names)

    def slices(self) -> dict[str, slice]:
        """Field name -> slice of the observation vector."""
        every = {"force": self.FORCE, "dforce": self.DFORCE, "position": self.POSITION, "velocity": self.VELOCITY}
        return {n: every[n] for n in self.names}

    def force(self, obs: np.ndarray) -> np.ndarray:
        """F_d (3,) N (a copy)."""
        return np.array(obs[self.FORCE], dtype=np.float64)

    def dforce(self, obs: np.ndarray) -> np.ndarray:
        """dF_d (3,) N (a copy)."""
        return np.array(obs[self.DFORCE], dtype=np.float64)

    def split(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F_d, dF_d)``, each (3,) N (copies): the controller's state of Eq. 19."""
        return self.force(obs), self.dforce(obs)

    def field(self, obs: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of ``obs`` (a copy); ``KeyError`` naming the fields when absent."""
        sl = self.slices().get(name)
        if sl is None:
            raise KeyError(f"observation field {name!r} not in this layout; fields are {self.names}")
        return np.array(obs[sl], dtype=np.float64)

    def pack(self, force: np.ndarray, dforce: np.ndarray, position: np.ndarray | None = None,
             velocity: np.ndarray | None = None) -> np.ndarray:
        """Build an observation (``size``,) from its fields, clipped to +-``limit``."""
        parts = [force, dforce]
        if self.extra:
            if position is None or velocity is None:
                raise ValueError("ObsLayout(extra=True).pack needs position and velocity")
            parts += [position, velocity]
        obs = np.concatenate(parts)
        if obs.dtype.kind != "f":
            obs = obs.astype(np.float64)
        # = np.clip(obs, -limit, limit) (NaN propagates the same), without np.clip's call overhead
        np.maximum(obs, -self.limit, out=obs)
        return np.minimum(obs, self.limit, out=obs)


#: The default observation layout (``[F, dF]``).
OBS_LAYOUT = ObsLayout()
