"""The free-guiding protocol of section 2.1.1: the person pushes the robot around freely.

The operator "manually guides the robot by applying forces with varying intensities and
directions, enabling free movement". Here the intended hand force is a sequence of segments:
a minimum-jerk transition (Flash & Hogan 1985) from the current intended force to a new one,
then a hold. Each new force has a random direction biased towards a roaming target (a point
drawn uniformly in the workspace box, re-drawn when the hand gets within 3 cm of it or after
``TARGET_TIMEOUT_S``), so that over a session the hand visits the whole box, as a person
calibrating for a task sweeps its workspace; near the walls it is also biased back towards
the centre. The magnitude is uniform in [force_min, force_max] (or below 2 N for a rest
segment). Held forces
wander slowly (an Ornstein-Uhlenbeck process) and carry a small physiological tremor
(8-12 Hz). The robot follows through an admittance, ``v = F_measured / D`` clamped by
``safety.sanitize_velocity`` and stopped at the virtual walls of the workspace box.
"""

from __future__ import annotations

import numpy as np

from myocollab.safety import sanitize_velocity
from myocollab.sim.participant.config import ParticipantConfig

#: Correlation time of the slow wander of a held force, s.
WOBBLE_TAU_S: float = 0.4
#: A roaming target not reached within this time is replaced, s.
TARGET_TIMEOUT_S: float = 20.0
#: Weight of the pull towards the roaming target relative to the random direction (unit vectors).
TARGET_PULL: float = 1.2


def min_jerk(s: float) -> float:
    """Minimum-jerk interpolation ``10 s^3 - 15 s^4 + 6 s^5`` for s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


class FreeGuidingProtocol:
    """Generates the intended hand force, one call per sub-step.

    Parameters
    ----------
    config : ParticipantConfig
    rng : numpy.random.Generator
        The protocol's own randomness.
    """

    def __init__(self, config: ParticipantConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        self.center = np.asarray(config.workspace_center_m, dtype=np.float64)
        self.half = np.asarray(config.workspace_half_extent_m, dtype=np.float64)
        self._from = np.zeros(3)
        self._to = np.zeros(3)
        self._t0 = 0.0
        self._ramp = 0.0
        self._end = 0.0
        self._wobble = np.zeros(3)
        self._tremor_hz = float(rng.uniform(8.0, 12.0))
        self._tremor_n = float(rng.uniform(0.05, 0.3))
        self._tremor_dir = rng.standard_normal(3)
        self._tremor_dir /= np.linalg.norm(self._tremor_dir)
        self._last_t = 0.0
        self._target = self._draw_target()
        self._target_t0 = 0.0

    def _draw_target(self) -> np.ndarray:
        return self.center + self.half * self.rng.uniform(-0.9, 0.9, 3)

    def _base(self, t: float) -> np.ndarray:
        if self._ramp <= 0:
            return self._to
        w = min_jerk((t - self._t0) / self._ramp)
        return self._from + w * (self._to - self._from)

    def _next_segment(self, t: float, hand_pos_m: np.ndarray) -> None:
        cfg, rng = self.config, self.rng
        self._from = self._base(t).copy()
        offset = (hand_pos_m - self.center) / self.half  # -1..1 inside the box
        to_target = self._target - hand_pos_m
        if float(np.linalg.norm(to_target)) < 0.03 or t - self._target_t0 > TARGET_TIMEOUT_S:
            self._target = self._draw_target()
            self._target_t0 = t
            to_target = self._target - hand_pos_m
        direction = rng.standard_normal(3)
        direction /= np.linalg.norm(direction)
        direction = direction + TARGET_PULL * to_target / max(float(np.linalg.norm(to_target)), 1e-9)
        # Near the walls, pull back towards the centre (the further out, the stronger).
        direction = direction - 1.5 * offset * float(np.max(np.abs(offset))) ** 3
        norm = float(np.linalg.norm(direction))
        direction = direction / norm if norm > 1e-9 else -offset / max(float(np.linalg.norm(offset)), 1e-9)
        if rng.random() < cfg.rest_probability:
            magnitude = float(rng.uniform(0.0, 2.0))
        else:
            magnitude = float(rng.uniform(cfg.force_min_n, cfg.force_max_n))
        self._to = magnitude * direction
        self._t0 = t
        self._ramp = float(rng.uniform(*cfg.ramp_s))
        self._end = t + self._ramp + float(rng.uniform(*cfg.hold_s))

    def demand(self, t_s: float, hand_pos_m: np.ndarray) -> np.ndarray:
        """Intended hand force at time ``t_s`` (s) with the hand at ``hand_pos_m``, shape (3,), N."""
        if t_s >= self._end:
            self._next_segment(t_s, hand_pos_m)
        dt = max(t_s - self._last_t, 0.0)
        self._last_t = t_s
        base = self._base(t_s)
        rho = np.exp(-dt / WOBBLE_TAU_S)
        self._wobble = rho * self._wobble + np.sqrt(1 - rho * rho) * self.rng.standard_normal(3)
        sd = self.config.wobble_fraction * float(np.linalg.norm(base)) + 0.3
        tremor = self._tremor_n * np.sin(2 * np.pi * self._tremor_hz * t_s) * self._tremor_dir
        return base + sd * self._wobble + tremor


class AdmittanceRobot:
    """The robot during free guiding: ``v = F / D``, clamped, with virtual workspace walls.

    Parameters
    ----------
    config : ParticipantConfig
    """

    def __init__(self, config: ParticipantConfig) -> None:
        self.damping = config.admittance_damping_n_s_m
        self.v_max = config.v_max_m_s
        center = np.asarray(config.workspace_center_m, dtype=np.float64)
        half = np.asarray(config.workspace_half_extent_m, dtype=np.float64)
        self.low = center - half
        self.high = center + half

    def move(self, position_m: np.ndarray, force_n: np.ndarray, dt_s: float) -> np.ndarray:
        """New handle position after ``dt_s`` s under the measured force ``force_n`` (3,), N."""
        v = sanitize_velocity(np.asarray(force_n, dtype=np.float64) / self.damping, self.v_max).velocity_m_s
        v = np.where((position_m >= self.high) & (v > 0), 0.0, v)
        v = np.where((position_m <= self.low) & (v < 0), 0.0, v)
        return np.minimum(np.maximum(position_m + v * dt_s, self.low), self.high)
