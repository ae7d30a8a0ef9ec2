"""The MuJoCo end effector behind the :class:`myocollab.interfaces.Robot` protocol.

For the online loop (``runtime``) and anything else that drives a robot by velocity: commands
go through :func:`myocollab.safety.sanitize_velocity`; the simulation advances one control cycle
per :meth:`MujocoRobot.advance` call (a fake clock drives it, nothing sleeps). A contact force
above ``config.f_stop_n`` stops the robot at once, as the real safety layer would.
"""

from __future__ import annotations

import numpy as np

from myocollab.interfaces import RobotState
from myocollab.safety import sanitize_velocity
from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.sim.assembly.physics import AssemblyPhysics

__all__ = ["MujocoRobot"]


class MujocoRobot:
    """Velocity-controlled simulated robot (structurally a :class:`myocollab.interfaces.Robot`).

    Parameters
    ----------
    config : AssemblyConfig, optional
        World and servo.
    physics : AssemblyPhysics, optional
        Share an existing physics instead of building one.

    Notes
    -----
    ``send_velocity`` holds a command; ``advance()`` runs one control cycle of physics with it;
    ``read_state`` reports without stepping. After :meth:`stop` further commands are ignored
    (zero velocity) until :meth:`enable`.
    """

    def __init__(self, config: AssemblyConfig | None = None, physics: AssemblyPhysics | None = None) -> None:
        self.physics = physics if physics is not None else AssemblyPhysics(config)
        self.config = self.physics.config
        self._cmd = np.zeros(3)
        self._stopped = False
        self.nonfinite_commands = 0
        self.safety_stops = 0

    def reset(self, position_m: np.ndarray | None = None) -> None:
        """Back to the start pose (or ``position_m``), at rest, enabled."""
        self.physics.reset(position_m)
        self._cmd = np.zeros(3)
        self._stopped = False

    def send_velocity(self, velocity_m_s: np.ndarray) -> None:
        """Command a velocity (3,) m/s: clamped to +-v_max, NaN/inf -> zero; ignored while stopped."""
        sv = sanitize_velocity(velocity_m_s, self.config.v_max_m_s)
        if sv.nonfinite:
            self.nonfinite_commands += 1
        self._cmd = np.zeros(3) if self._stopped else sv.velocity_m_s

    def advance(self) -> float:
        """Run one control cycle with the held command; returns the cycle's peak contact force, N."""
        if self._stopped:
            self.physics.hold()
        res = self.physics.step_cycle(np.zeros(3) if self._stopped else self._cmd)
        if res.contact_force_max_n > self.config.f_stop_n and not self._stopped:
            self.safety_stops += 1
            self.stop()
        return res.contact_force_max_n

    def read_state(self) -> RobotState:
        """Newest state: time, tip position, velocity, mean contact force of the last cycle."""
        p = self.physics
        return RobotState(
            t_s=p.time_s,
            position_m=p.position_m(),
            velocity_m_s=p.velocity_m_s(),
            contact_force_n=p.contact_force_vector_n(),
            stopped=self._stopped,
        )

    def stop(self) -> None:
        """Bring the robot to rest now (freeze the servo reference); idempotent."""
        self._stopped = True
        self._cmd = np.zeros(3)
        self.physics.hold()

    def enable(self) -> None:
        """Accept commands again after :meth:`stop`."""
        self._stopped = False
