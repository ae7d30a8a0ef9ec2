"""The small protocols through which the stages plug into each other.

Kept in one module so that ``sim`` can accept a force estimator, and ``runtime`` a
controller and a robot, without importing ``force`` or ``control``. Every implementation
satisfies these structurally (no inheritance needed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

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


@dataclass(frozen=True)
class RobotState:
    """What a robot reports each cycle.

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
