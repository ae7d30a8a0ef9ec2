"""Robots without hardware: an ideal velocity-tracking point and a logging wrapper.

Real drivers implement :class:`myocollab.interfaces.Robot` (``send_velocity``, ``read_state``,
``stop``); see "Writing a driver for a real robot" in ``docs/runtime.md``. The MuJoCo assembly
robot is ``myocollab.sim.assembly.robot.MujocoRobot``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from myocollab.interfaces import Robot, RobotState
from myocollab.runtime.clock import Clock

#: The contact force of a robot without a contact model, N (shared and read-only: no array per cycle).
_NO_CONTACT = np.zeros(3)
_NO_CONTACT.setflags(write=False)
#: Builds the per-cycle RobotState named tuple in one C call (see ``runtime.sources``).
_tuple_new = tuple.__new__


class KinematicRobot:
    """An end effector that tracks the commanded velocity exactly (no dynamics, no contact sensor).

    Position is integrated between calls on the given clock, so it moves at the commanded
    velocity for as long as the command is held.

    Parameters
    ----------
    clock : Clock
        Time base (the loop's clock).
    position_m : array_like, shape (3,), m
        Start position.
    contact_force_fn : callable, optional
        ``position (3,) m -> contact force (3,) N``; default: no contact (zeros). Tests use it to
        put a wall in the workspace.
    """

    def __init__(
        self,
        clock: Clock,
        position_m: np.ndarray | None = None,
        contact_force_fn: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.clock = clock
        p = [0.0, 0.0, 0.0] if position_m is None else np.asarray(position_m, dtype=np.float64).reshape(3).tolist()
        self._p = p  # position and velocity as Python floats: 3-vector arithmetic without numpy calls
        self._v = [0.0, 0.0, 0.0]
        self.stopped = False
        self.contact_force_fn = contact_force_fn
        self.n_commands = 0
        self.n_stops = 0
        self._t_last = clock.now()

    @property
    def position_m(self) -> np.ndarray:
        """Position now, shape (3,), m (a new array)."""
        return np.array(self._p)

    @property
    def velocity_m_s(self) -> np.ndarray:
        """Commanded velocity, shape (3,), m/s (a new array)."""
        return np.array(self._v)

    def _integrate(self) -> None:
        t = self.clock.now()
        dt = t - self._t_last
        p, v = self._p, self._v
        p[0] += v[0] * dt
        p[1] += v[1] * dt
        p[2] += v[2] * dt
        self._t_last = t

    def send_velocity(self, velocity_m_s: np.ndarray) -> None:
        if type(velocity_m_s) is np.ndarray and velocity_m_s.shape == (3,):
            v = velocity_m_s.tolist()
        else:
            v = np.asarray(velocity_m_s, dtype=np.float64).reshape(3).tolist()
        self._integrate()
        self._v = v
        self.stopped = False
        self.n_commands += 1

    def read_state(self) -> RobotState:
        self._integrate()
        position = np.array(self._p)
        if self.contact_force_fn is None:
            contact = _NO_CONTACT
        else:
            contact = np.asarray(self.contact_force_fn(position), dtype=np.float64).reshape(3)
        return _tuple_new(RobotState, (self._t_last, position, np.array(self._v), contact, self.stopped))

    def stop(self) -> None:
        self._integrate()
        self._v = [0.0, 0.0, 0.0]
        self.stopped = True
        self.n_stops += 1


class CommandLog:
    """Wraps a :class:`Robot` and remembers every command (tests and replay checks)."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.commands: list[np.ndarray] = []
        self.n_stops = 0

    def send_velocity(self, velocity_m_s: np.ndarray) -> None:
        self.commands.append(np.asarray(velocity_m_s, dtype=np.float64).copy())
        self.robot.send_velocity(velocity_m_s)

    def read_state(self) -> RobotState:
        return self.robot.read_state()

    def stop(self) -> None:
        self.n_stops += 1
        self.robot.stop()


class SteppedSimRobot:
    """Runs a simulated robot's physics one control cycle per command (for the live loop).

    ``sim.assembly.robot.MujocoRobot`` holds a command and steps its physics only in
    ``advance()``; this adapter advances it once per :meth:`send_velocity` / :meth:`stop`, so
    the simulation moves in step with the loop. After a :meth:`stop` issued here, the next
    command re-enables the robot; a stop the robot made itself (its own contact limit) is
    never undone here.

    Parameters
    ----------
    robot : object
        Has ``send_velocity``, ``read_state``, ``stop``, ``advance`` and ``enable``.
    """

    def __init__(self, robot: object) -> None:
        self.robot = robot
        self._held_by_us = False

    def send_velocity(self, velocity_m_s: np.ndarray) -> None:
        r = self.robot
        if self._held_by_us:
            r.enable()  # type: ignore[attr-defined]
            self._held_by_us = False
        r.send_velocity(velocity_m_s)  # type: ignore[attr-defined]
        r.advance()  # type: ignore[attr-defined]

    def read_state(self) -> RobotState:
        return self.robot.read_state()  # type: ignore[attr-defined,no-any-return]

    def stop(self) -> None:
        r = self.robot
        if not r.read_state().stopped:  # type: ignore[attr-defined]
            self._held_by_us = True
        r.stop()  # type: ignore[attr-defined]
        r.advance()  # type: ignore[attr-defined]
