"""The MuJoCo end effector behind the :class:`myocollab.interfaces.Robot` protocol.

For the online loop (``runtime``) and anything else that drives a robot by velocity: commands
go through :func:`myocollab.safety.sanitize_velocity`. The simulation advances in whole control
cycles, either explicitly (:meth:`MujocoRobot.advance`) or, when a ``clock`` is given, up to
the clock's time whenever the robot is commanded or read (so a fake clock drives it and
nothing sleeps). A contact force above ``config.f_stop_n`` triggers a latched protective stop,
as a real robot's would; it is cleared only by :meth:`MujocoRobot.enable`. A plain
:meth:`MujocoRobot.stop` holds the robot until the next command (like the runtime's
``KinematicRobot``).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from myocollab.interfaces import RobotState
from myocollab.safety import sanitize_velocity
from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.sim.assembly.physics import AssemblyPhysics

__all__ = ["MujocoRobot"]


class _Clock(Protocol):
    def now(self) -> float: ...


class MujocoRobot:
    """Velocity-controlled simulated robot (structurally a :class:`myocollab.interfaces.Robot`).

    Parameters
    ----------
    config : AssemblyConfig, optional
        World and servo.
    physics : AssemblyPhysics, optional
        Share an existing physics instead of building one.
    clock : object with ``now() -> float`` (s), optional
        When given, the physics is advanced to the clock's time (whole control cycles) on every
        :meth:`send_velocity` and :meth:`read_state`; the clock's time at construction is the
        robot's time zero.
    """

    def __init__(
        self,
        config: AssemblyConfig | None = None,
        physics: AssemblyPhysics | None = None,
        clock: _Clock | None = None,
    ) -> None:
        self.physics = physics if physics is not None else AssemblyPhysics(config)
        self.config = self.physics.config
        self.clock = clock
        self._t0 = clock.now() if clock is not None else 0.0
        self._cmd = np.zeros(3)
        self._held = False
        self._protective = False
        self.nonfinite_commands = 0
        self.safety_stops = 0
        self.last_peak_contact_n = 0.0

    @property
    def stopped(self) -> bool:
        """Held by :meth:`stop` or by a protective stop."""
        return self._held or self._protective

    def reset(self, position_m: np.ndarray | None = None) -> None:
        """Back to the start pose (or ``position_m``), at rest, enabled; the clock's now is time zero."""
        self.physics.reset(position_m)
        self._cmd = np.zeros(3)
        self._held = False
        self._protective = False
        self._t0 = self.clock.now() if self.clock is not None else 0.0

    def _sync(self) -> None:
        if self.clock is None:
            return
        target = self.clock.now() - self._t0
        cycle = self.config.control_cycle_s
        n = int((target - self.physics.time_s) / cycle + 1e-6)
        for _ in range(max(0, n)):
            self.advance()

    def send_velocity(self, velocity_m_s: np.ndarray) -> None:
        """Command a velocity (3,) m/s: clamped to +-v_max, NaN/inf -> zero.

        Releases a :meth:`stop` hold; ignored (zero) during a protective stop.
        """
        self._sync()
        sv = sanitize_velocity(velocity_m_s, self.config.v_max_m_s)
        if sv.nonfinite:
            self.nonfinite_commands += 1
        self._held = False
        self._cmd = np.zeros(3) if self._protective else sv.velocity_m_s

    def advance(self) -> float:
        """Run one control cycle with the held command; returns the cycle's peak contact force, N."""
        moving = not self.stopped
        res = self.physics.step_cycle(self._cmd if moving else np.zeros(3))
        self.last_peak_contact_n = res.contact_force_max_n
        if res.contact_force_max_n > self.config.f_stop_n and not self._protective:
            self.safety_stops += 1
            self._protective = True
            self._cmd = np.zeros(3)
            self.physics.hold()
        return res.contact_force_max_n

    def read_state(self) -> RobotState:
        """Newest state: time, tip position, velocity, mean contact force of the last cycle."""
        self._sync()
        p = self.physics
        return RobotState(
            t_s=p.time_s + self._t0,
            position_m=p.position_m(),
            velocity_m_s=p.velocity_m_s(),
            contact_force_n=p.contact_force_vector_n(),
            stopped=self.stopped,
        )

    def stop(self) -> None:
        """Bring the robot to rest now (freeze the servo reference); idempotent."""
        self._sync()
        self._held = True
        self._cmd = np.zeros(3)
        self.physics.hold()

    def enable(self) -> None:
        """Clear a protective stop (and a hold)."""
        self._protective = False
        self._held = False
