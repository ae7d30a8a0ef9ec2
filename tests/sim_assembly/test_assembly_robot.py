"""MujocoRobot: the Robot protocol over the assembly physics."""

from __future__ import annotations

import numpy as np

from myocollab.interfaces import Robot
from myocollab.sim.assembly import AssemblyConfig
from myocollab.sim.assembly.robot import MujocoRobot


def test_is_a_robot_and_moves() -> None:
    r = MujocoRobot()
    assert isinstance(r, Robot)
    s0 = r.read_state()
    r.send_velocity(np.array([0.05, 0.0, 0.0]))  # clamped to 0.02
    for _ in range(20):
        r.advance()
    s = r.read_state()
    assert s.t_s > s0.t_s
    assert abs(s.velocity_m_s[0] - 0.02) < 1e-4
    assert 0.015 < s.position_m[0] - s0.position_m[0] < 0.02


def test_nan_command_is_zero_and_counted() -> None:
    r = MujocoRobot()
    r.send_velocity(np.array([np.inf, 0.0, 0.0]))
    for _ in range(5):
        r.advance()
    assert r.nonfinite_commands == 1
    assert np.linalg.norm(r.read_state().velocity_m_s) < 1e-9


def test_stop_is_idempotent_and_holds_until_next_command() -> None:
    r = MujocoRobot()
    r.send_velocity(np.array([0.02, 0.02, 0.0]))
    for _ in range(10):
        r.advance()
    r.stop()
    r.stop()
    x0 = r.read_state().position_m
    for _ in range(10):
        r.advance()
    s = r.read_state()
    assert s.stopped and np.linalg.norm(s.position_m - x0) < 0.002
    x1 = s.position_m
    r.send_velocity(np.array([0.02, 0.0, 0.0]))  # a new command releases the hold
    for _ in range(10):
        r.advance()
    assert not r.read_state().stopped and r.read_state().position_m[0] > x1[0] + 0.003


def test_clock_drives_the_physics() -> None:
    class Clock:
        t = 10.0

        def now(self) -> float:
            return self.t

    c = Clock()
    r = MujocoRobot(clock=c)
    r.send_velocity(np.array([0.01, 0.0, 0.0]))
    c.t += 1.0
    s = r.read_state()
    assert abs(s.t_s - 11.0) < 1e-6
    assert abs(s.position_m[0] - (-0.3) - 0.01 * 1.0) < 0.001


def test_excess_contact_force_stops_the_robot() -> None:
    r = MujocoRobot(AssemblyConfig(start_offset_m=(0.004, 0.0, 0.002)))
    r.send_velocity(np.array([0.0, 0.0, -0.02]))
    for _ in range(60):
        r.advance()
        if r.read_state().stopped:
            break
    assert r.read_state().stopped and r.safety_stops == 1
    # latched: a new command does not move it until enable()
    r.send_velocity(np.array([0.0, 0.0, -0.02]))
    z0 = r.read_state().position_m[2]
    for _ in range(5):
        r.advance()
    assert r.read_state().stopped and abs(r.read_state().position_m[2] - z0) < 5e-4  # elastic unloading only
    r.enable()
    r.send_velocity(np.array([0.0, 0.0, 0.01]))
    for _ in range(5):
        r.advance()
    assert r.read_state().position_m[2] > z0
