"""The simulated human operator of the collaborative assembly (paper sections 3.3.2, 4.4).

The operator wants the peg over the hole and then in it. It plans its own hand motion and
pushes the robot's handle through the impedance of its arm around that plan:

``F = D_ff * v_plan + K * (x_plan - x~) + B * (v_plan - v~) + F_int + noise``   (clipped to |F| <= F_max)

- ``x~, v~`` are the robot's position and velocity as the operator perceives them, delayed by
  its reaction time (150-250 ms, quantised to control cycles).
- ``D_ff * v_plan`` is the push the operator has learnt a compliant partner needs to move at the
  planned speed; the impedance terms make it push harder when the robot lags and ease off or
  pull back when it overshoots; ``F_int`` (leaky integral of the position error) is the slow
  "push more when it still has not moved".
- The plan goes through the four sub-motions of Figure 6: **accel** (minimum-jerk velocity
  rise), **rapid** transfer at the operator's cruise speed (at most 0.02 m/s on every axis),
  **decel** (minimum-jerk fall) to a hover point a few mm above the *perceived* hole, and
  **fine** adjustment: lateral alignment first, then a slow descent with force regulation on
  contact and the insertion. When the robot lags far behind, the plan waits for it.
- Perception: the hole is seen with an error of a few mm; close-range vision shrinks it in the
  fine phase and contact cues (the lateral push of the rim on the peg, felt through the robot)
  correct it.
- Motor noise is signal dependent (standard deviation ``sigma_0 + c * |F|``), low-pass (an
  Ornstein-Uhlenbeck process with 100 ms time constant).

Participants differ through :meth:`OperatorParams.sample` (one generator per participant
seed); a trial's noise comes from the generator handed to :meth:`SimulatedOperator.reset`.
In ``mode="pretrain"`` (section 4.4) the operator moves the robot back and forth along X with
the same planner and no assembly.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from myocollab.sim.assembly.config import AssemblyConfig

__all__ = ["PHASES", "OperatorOutput", "OperatorParams", "SimulatedOperator", "min_jerk_profile"]

#: The sub-motion labels of Figure 6, in order (T1..T4).
PHASES: tuple[str, ...] = ("accel", "rapid", "decel", "fine")


def _smooth(u: float) -> float:
    """Minimum-jerk blend 10u^3 - 15u^4 + 6u^5 on [0, 1]."""
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _smooth_int(u: float) -> float:
    """Integral of :func:`_smooth` from 0 to u (u in [0, 1])."""
    u = min(max(u, 0.0), 1.0)
    return u**4 * (2.5 + u * (-3.0 + u))


def min_jerk_profile(
    tau_s: float, length_m: float, v_cruise_m_s: float, t_accel_s: float, t_decel_s: float
) -> tuple[float, float, str]:
    """Travelled distance, speed and phase of a minimum-jerk-blended trapezoidal profile.

    The speed rises as ``v_c * s(t / T_a)`` with the minimum-jerk blend
    ``s(u) = 10u^3 - 15u^4 + 6u^5``, cruises at ``v_c`` and falls symmetrically over ``T_d``;
    the cruise length is chosen so that the distance is ``length_m``. If the distance is too
    short to reach ``v_c``, the cruise speed is lowered so the profile has no cruise.

    Parameters
    ----------
    tau_s : float
        Plan time, s.
    length_m, v_cruise_m_s, t_accel_s, t_decel_s : float
        Path length (m), cruise speed (m/s), blend durations (s).

    Returns
    -------
    s_m : float
        Distance along the path, m, in [0, length_m].
    v_m_s : float
        Speed along the path, m/s.
    phase : str
        ``"accel"``, ``"rapid"``, ``"decel"`` or ``"fine"`` (after the end).
    """
    ta, td = t_accel_s, t_decel_s
    vc = v_cruise_m_s
    tc = length_m / vc - 0.5 * (ta + td)
    if tc < 0.0:
        vc = length_m / (0.5 * (ta + td))
        tc = 0.0
    if tau_s <= 0.0:
        return 0.0, 0.0, "accel"
    if tau_s < ta:
        return vc * ta * _smooth_int(tau_s / ta), vc * _smooth(tau_s / ta), "accel"
    s_a = 0.5 * vc * ta
    if tau_s < ta + tc:
        return s_a + vc * (tau_s - ta), vc, "rapid"
    t_end = ta + tc + td
    if tau_s < t_end:
        u = (t_end - tau_s) / td
        return length_m - vc * td * _smooth_int(u), vc * _smooth(u), "decel"
    return length_m, 0.0, "fine"


@dataclass(frozen=True)
class OperatorParams:
    """One operator's habits (fixed per participant).

    Attributes
    ----------
    reaction_delay_s : float
        Delay with which the robot's state is perceived, s.
    perception_error_m : tuple of float
        Initial error (x, y) of the perceived hole position, m.
    visual_residual_m : float
        Error left after close-range visual refinement in the fine phase, m.
    cruise_fraction : float
        Planned peak speed on the fastest axis as a fraction of ``v_max``.
    t_accel_s, t_decel_s : float
        Durations of the minimum-jerk acceleration and deceleration, s.
    drive_gain_n_s_m : float
        Feed-forward push per planned speed, N s/m.
    stiffness_n_m, damping_n_s_m : float
        Arm impedance around the plan, N/m and N s/m.
    integral_gain_n_m_s : float
        Gain of the leaky integral of the position error, N/(m s).
    noise_floor_n, noise_rel : float
        Motor noise standard deviation ``noise_floor_n + noise_rel * |F|``, N.
    max_force_n : float
        Largest hand force, N.
    hover_m : float
        Height of the hover point above the fixture, m.
    descend_m_s : float
        Planned descent/insertion speed, m/s.
    contact_target_n : float
        Contact force the operator is content to press with while searching, N.
    contact_gain : float
        Hand force per newton of contact-force excess (pull back when pressing too hard).
    align_tol_m : float
        Perceived lateral error below which the operator starts to descend, m.
    """

    reaction_delay_s: float = 0.2
    perception_error_m: tuple[float, float] = (0.0, 0.0)
    visual_residual_m: float = 0.0006
    cruise_fraction: float = 0.92
    t_accel_s: float = 2.0
    t_decel_s: float = 2.0
    drive_gain_n_s_m: float = 850.0
    stiffness_n_m: float = 500.0
    damping_n_s_m: float = 100.0
    integral_gain_n_m_s: float = 800.0
    noise_floor_n: float = 0.15
    noise_rel: float = 0.05
    max_force_n: float = 40.0
    hover_m: float = 0.0035
    descend_m_s: float = 0.008
    contact_target_n: float = 6.0
    contact_gain: float = 0.15
    align_tol_m: float = 0.0008

    @classmethod
    def sample(cls, seed: int) -> OperatorParams:
        """Habits of participant ``seed`` (same seed -> same operator)."""
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x0E7A]))
        err = np.clip(rng.normal(0.0, 0.0025, size=2), -0.005, 0.005)
        return cls(
            reaction_delay_s=float(rng.uniform(0.15, 0.25)),
            perception_error_m=(float(err[0]), float(err[1])),
            visual_residual_m=float(rng.uniform(0.0003, 0.0009)),
            cruise_fraction=float(rng.uniform(0.85, 0.97)),
            t_accel_s=float(rng.uniform(1.5, 2.5)),
            t_decel_s=float(rng.uniform(1.5, 2.5)),
            drive_gain_n_s_m=float(rng.uniform(750.0, 1000.0)),
            stiffness_n_m=float(rng.uniform(400.0, 700.0)),
            damping_n_s_m=float(rng.uniform(80.0, 150.0)),
            integral_gain_n_m_s=float(rng.uniform(600.0, 1000.0)),
            noise_floor_n=float(rng.uniform(0.1, 0.25)),
            noise_rel=float(rng.uniform(0.03, 0.08)),
            max_force_n=float(rng.uniform(35.0, 40.0)),
            hover_m=float(rng.uniform(0.002, 0.005)),
            descend_m_s=float(rng.uniform(0.006, 0.01)),
            contact_target_n=float(rng.uniform(4.0, 8.0)),
            contact_gain=float(rng.uniform(0.1, 0.2)),
            align_tol_m=float(rng.uniform(0.0006, 0.001)),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable copy."""
        d = asdict(self)
        d["perception_error_m"] = list(self.perception_error_m)
        return d


@dataclass(frozen=True)
class OperatorOutput:
    """The operator's hand force for one control cycle and what it was planning.

    Attributes
    ----------
    force_n : ndarray, shape (3,), N
        True hand force on the handle (robot base frame).
    phase : str
        Planned sub-motion, one of :data:`PHASES`.
    x_plan_m, v_plan_m_s : ndarray, shape (3,)
        Planned hand position (m) and velocity (m/s).
    stage : str
        Finer internal stage (``transfer``, ``align``, ``descend``, ``contact``, ``lift``, ``stroke``, ``pause``).
    """

    force_n: np.ndarray
    phase: str
    x_plan_m: np.ndarray
    v_plan_m_s: np.ndarray
    stage: str


class SimulatedOperator:
    """A person guiding the robot through the assembly (or the X-axis pre-training strokes).

    Parameters
    ----------
    params : OperatorParams
        The participant's habits.
    config : AssemblyConfig
        World geometry and timing (hole at the origin, start offset, v_max, cycle).
    mode : {"assembly", "pretrain"}
        Peg-in-hole, or repeated strokes along X without assembly (section 4.4).
    """

    def __init__(self, params: OperatorParams, config: AssemblyConfig, mode: str = "assembly") -> None:
        if mode not in ("assembly", "pretrain"):
            raise ValueError(f"SimulatedOperator.mode must be 'assembly' or 'pretrain', got {mode!r}")
        self.params = params
        self.config = config
        self.mode = mode
        self.dt_s = config.control_cycle_s
        self.delay_cycles = max(0, int(round(params.reaction_delay_s / self.dt_s)))
        self.rng = np.random.default_rng(0)
        self.reset(np.array([-config.start_offset_m[0], -config.start_offset_m[1], config.start_offset_m[2]]))

    # ------------------------------------------------------------------ set-up
    def reset(self, position_m: np.ndarray, rng: np.random.Generator | None = None) -> None:
        """Start a trial with the robot at rest at ``position_m`` (3,), m; ``rng`` drives the noise."""
        if rng is not None:
            self.rng = rng
        p = self.params
        x0 = np.asarray(position_m, dtype=np.float64).copy()
        n = self.delay_cycles + 1
        self._hist_x: deque[np.ndarray] = deque([x0.copy() for _ in range(n)], maxlen=n + 1)
        self._hist_v: deque[np.ndarray] = deque([np.zeros(3) for _ in range(n)], maxlen=n + 1)
        self._hist_f: deque[np.ndarray] = deque([np.zeros(3) for _ in range(n)], maxlen=n + 1)
        self._hole_est = np.array([p.perception_error_m[0], p.perception_error_m[1], 0.0])
        self._noise = np.zeros(3)
        self._f_int = np.zeros(3)
        self._x_plan = x0.copy()
        self._v_plan = np.zeros(3)
        self._tau = 0.0
        self._t = 0.0
        self._stage_t0 = 0.0
        self._x0 = x0
        if self.mode == "assembly":
            self._stage = "transfer"
            self._seg_start = x0.copy()
            self._seg_end = self._hover_point()
        else:
            self._stage = "stroke"
            self._stroke_sign = 1.0
            self._new_stroke(x0)
        self._last_phase = "accel"

    def _hover_point(self) -> np.ndarray:
        return np.array([self._hole_est[0], self._hole_est[1], self.params.hover_m])

    def _new_stroke(self, x_from: np.ndarray) -> None:
        amp = float(self.rng.uniform(0.06, 0.12))
        self._seg_start = x_from.copy()
        self._seg_end = x_from.copy()
        self._seg_end[0] = self._x0[0] + (amp if self._stroke_sign > 0 else 0.0)
        self._stroke_vc = float(self.rng.uniform(0.5, 1.0)) * self.params.cruise_fraction * self.config.v_max_m_s
        self._tau = 0.0

    # ------------------------------------------------------------------ planning
    def _segment(self, v_axis_max: float) -> tuple[np.ndarray, np.ndarray, str]:
        """Plan point along the current straight segment at plan time ``self._tau``."""
        p = self.params
        delta = self._seg_end - self._seg_start
        length = math.sqrt(float(delta @ delta))
        if length < 1e-9:
            return self._seg_end.copy(), np.zeros(3), "fine"
        u = delta / length
        vc = v_axis_max / max(abs(float(u[0])), abs(float(u[1])), abs(float(u[2])))
        s, v, phase = min_jerk_profile(self._tau, length, vc, p.t_accel_s, p.t_decel_s)
        return self._seg_start + s * u, v * u, phase

    def _plan(self, x_seen: np.ndarray, v_seen: np.ndarray, f_seen: np.ndarray) -> tuple[str, str]:
        """Advance the plan by one cycle; returns (phase, stage)."""
        p, dt = self.params, self.dt_s
        # The plan waits for a robot that lags far behind (a person does not pull a target away).
        e = self._x_plan - x_seen
        if self._stage in ("transfer", "stroke"):
            # only a robot *behind* the plan along the path makes the operator wait
            d = self._seg_end - self._seg_start
            nd = math.sqrt(float(d @ d))
            lag = max(0.0, float(e @ d) / nd) if nd > 1e-9 else 0.0
        else:
            lag = math.sqrt(float(e @ e))
        slow = 1.0 / (1.0 + (lag / 0.015) ** 2)
        if self.mode == "pretrain":
            return self._plan_pretrain(slow)
        f_c = math.sqrt(float(f_seen @ f_seen))
        in_contact = f_c > 1.0
        # Close-range vision: within a few cm of the hole the perceived hole converges to
        # the true one (time constant 0.7 s), up to the operator's visual residual.
        if math.hypot(x_seen[0] - self._hole_est[0], x_seen[1] - self._hole_est[1]) < 0.03:
            err = self._hole_est[:2]
            n = math.hypot(float(err[0]), float(err[1]))
            if n > p.visual_residual_m:
                self._hole_est[:2] = err * max(p.visual_residual_m / n, math.exp(-dt / 0.7))
        # Contact cue: over the hole the rim pushes the peg towards the hole axis.
        if in_contact and x_seen[2] > -0.002:
            f_lat = f_seen[:2]
            n_lat = math.hypot(float(f_lat[0]), float(f_lat[1]))
            if n_lat > 0.15 * f_c:
                self._hole_est[:2] = x_seen[:2] + 0.002 * f_lat / n_lat
            # a flat (vertical) contact says only "not over the hole"; vision keeps refining
        if self._stage == "transfer":
            self._tau += dt * slow
            self._seg_end = self._hover_point()
            x, v, phase = self._segment(p.cruise_fraction * self.config.v_max_m_s)
            self._x_plan, self._v_plan = x, v
            if phase == "fine":
                self._go("align")
            return (phase if phase != "fine" else "decel"), "transfer"
        target = self._hover_point()
        if self._stage == "align":
            self._track(target, 0.006, slow)
            lat = math.hypot(float(x_seen[0] - self._hole_est[0]), float(x_seen[1] - self._hole_est[1]))
            if lat < p.align_tol_m and math.sqrt(float(v_seen @ v_seen)) < 0.002 and self._t - self._stage_t0 > 0.5:
                self._go("descend")
            return "fine", "align"
        if self._stage in ("descend", "contact"):
            depth_goal = -(self.config.success_depth_m + 0.005)
            goal = np.array([self._hole_est[0], self._hole_est[1], depth_goal])
            if x_seen[2] < -0.001:
                goal[:2] = x_seen[:2]  # below the fixture top it can only be in the hole: push down
            if in_contact and f_c > p.contact_target_n and x_seen[2] > -0.002:
                self._stage = "contact"
                # Stop descending; hold where the robot is and regulate the press.
                self._x_plan[2] = x_seen[2]
                self._v_plan[2] = 0.0
                self._track(np.array([goal[0], goal[1], x_seen[2]]), 0.004, slow)
                if self._t - self._stage_t0 > 3.0:
                    self._go("lift")
            else:
                if self._stage == "contact":
                    self._stage = "descend"
                self._track(goal, p.descend_m_s, slow)
            return "fine", self._stage
        # lift: back to the hover point, then align again
        self._track(target, 0.006, slow)
        if abs(x_seen[2] - target[2]) < 0.001:
            self._go("align")
        return "fine", "lift"

    def _plan_pretrain(self, slow: float) -> tuple[str, str]:
        if self._stage == "stroke":
            self._tau += self.dt_s * slow
            x, v, phase = self._segment(self._stroke_vc)
            self._x_plan, self._v_plan = x, v
            if phase == "fine":
                self._go("pause")
                self._pause_s = float(self.rng.uniform(0.3, 1.0))
                return "fine", "pause"
            return phase, "stroke"
        self._v_plan = np.zeros(3)
        if self._t - self._stage_t0 > self._pause_s:
            self._stroke_sign = -self._stroke_sign
            self._new_stroke(self._x_plan)
            self._go("stroke")
        return "fine", "pause"

    def _go(self, stage: str) -> None:
        self._stage = stage
        self._stage_t0 = self._t

    def _track(self, target: np.ndarray, v_max: float, slow: float) -> None:
        """Move the plan point towards ``target`` smoothly (critically damped, speed-capped)."""
        dt = self.dt_s
        w = 2.0
        err = target - self._x_plan
        v_des = np.minimum(np.maximum(w * err, -v_max), v_max) * slow
        # first-order smoothing of the planned velocity keeps the plan C1
        self._v_plan = self._v_plan + (v_des - self._v_plan) * min(1.0, dt * 4.0)
        self._x_plan = self._x_plan + self._v_plan * dt

    # ------------------------------------------------------------------ acting
    def step(
        self,
        position_m: np.ndarray,
        velocity_m_s: np.ndarray,
        contact_force_n: np.ndarray | None = None,
    ) -> OperatorOutput:
        """Perceive the robot (with delay), advance the plan and return the hand force.

        Parameters
        ----------
        position_m : ndarray, shape (3,), m
            Peg-tip position now.
        velocity_m_s : ndarray, shape (3,), m/s
            Robot velocity now.
        contact_force_n : ndarray, shape (3,), N, optional
            Net peg-fixture contact force on the peg now.
        """
        p, dt = self.params, self.dt_s
        self._hist_x.append(np.asarray(position_m, dtype=np.float64).copy())
        self._hist_v.append(np.asarray(velocity_m_s, dtype=np.float64).copy())
        self._hist_f.append(np.zeros(3) if contact_force_n is None else np.asarray(contact_force_n, dtype=np.float64).copy())
        x_seen = self._hist_x.popleft()
        v_seen = self._hist_v.popleft()
        f_seen = self._hist_f.popleft()
        phase, stage = self._plan(x_seen, v_seen, f_seen)
        self._t += dt
        err = self._x_plan - x_seen
        # Leaky integral: a persistent lag makes the operator push harder, slowly.
        self._f_int = self._f_int * math.exp(-dt / 1.0) + p.integral_gain_n_m_s * err * dt
        f = p.drive_gain_n_s_m * self._v_plan + p.stiffness_n_m * err + p.damping_n_s_m * (self._v_plan - v_seen) + self._f_int
        if stage == "contact":
            # Regulate the press on the fixture: pull back when pressing harder than intended.
            f[2] = p.contact_gain * (float(f_seen[2]) - p.contact_target_n)
            self._f_int[2] = 0.0
        # signal-dependent, low-pass motor noise
        sigma = p.noise_floor_n + p.noise_rel * np.abs(f)
        a = math.exp(-dt / 0.1)
        self._noise = a * self._noise + math.sqrt(1.0 - a * a) * sigma * self.rng.standard_normal(3)
        f = f + self._noise
        n = math.sqrt(float(f @ f))
        if n > p.max_force_n:
            f *= p.max_force_n / n
        self._last_phase = phase
        return OperatorOutput(f, phase, self._x_plan.copy(), self._v_plan.copy(), stage)

    @property
    def perceived_hole_m(self) -> np.ndarray:
        """Where the operator currently believes the hole is, shape (3,), m."""
        return self._hole_est.copy()
