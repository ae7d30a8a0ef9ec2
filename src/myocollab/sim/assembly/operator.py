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
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import numpy as np

from myocollab.jit import BufferViews, kernel
from myocollab.sim.assembly._draws import NormalDraws, draws_size, take_draw
from myocollab.sim.assembly.config import AssemblyConfig

__all__ = ["PHASES", "STAGES", "OperatorOutput", "OperatorParams", "SimulatedOperator", "min_jerk_profile"]

#: The sub-motion labels of Figure 6, in order (T1..T4).
PHASES: tuple[str, ...] = ("accel", "rapid", "decel", "fine")

#: The operator's finer internal stages (:attr:`OperatorOutput.stage`), by code.
STAGES: tuple[str, ...] = ("transfer", "align", "descend", "contact", "lift", "stroke", "pause")
_ACCEL, _RAPID, _DECEL, _FINE = 0, 1, 2, 3
_TRANSFER, _ALIGN, _DESCEND, _CONTACT, _LIFT, _STROKE, _PAUSE = 0, 1, 2, 3, 4, 5, 6
#: Events of :func:`_plan_kernel` that need a draw from the operator's generator (pre-training).
_EV_PAUSE, _EV_STROKE = 1, 2

# Layout of the operator's state vector (float64): 3-vectors, then scalars.
_HOLE, _NOISE, _FINT, _XPLAN, _VPLAN, _SEG0, _SEG1, _X0 = 0, 3, 6, 9, 12, 15, 18, 21
_TAU, _T, _STAGE_T0, _SIGN, _STROKE_VC, _PAUSE_S, _STAGE, _HEAD = 24, 25, 26, 27, 28, 29, 30, 31
_STATE_N = 32
# Layout of the parameter vector (float64).
(_P_DT, _P_VIS, _P_CRUISE, _P_TA, _P_TD, _P_DRIVE, _P_K, _P_B, _P_KI, _P_FLOOR, _P_REL, _P_FMAX, _P_HOVER,
 _P_DESCEND, _P_CTARGET, _P_CGAIN, _P_ALIGN, _P_SUCCESS) = range(18)
_PARAM_N = 18
# Layout of the operator's one flat buffer: state, parameters, perceived triple (3, 3), the motor
# noise's draws read ahead (assembly mode; ``_draws``), ring (3, L, 3).
_BUF_PRM, _BUF_SEEN, _BUF_DRAWS = _STATE_N, _STATE_N + _PARAM_N, _STATE_N + _PARAM_N + 9
_BUF_HIST = _BUF_DRAWS + draws_size()
#: Bit of :func:`assembly_operator_step`'s code: the draws are used up, refill them.
REFILL = 1 << 8


@kernel
def _smooth(u: float) -> float:
    """Minimum-jerk blend 10u^3 - 15u^4 + 6u^5 on [0, 1]."""
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


@kernel
def _smooth_int(u: float) -> float:
    """Integral of :func:`_smooth` from 0 to u (u in [0, 1])."""
    u = min(max(u, 0.0), 1.0)
    return u**4.0 * (2.5 + u * (-3.0 + u))


@kernel
def _min_jerk(
    tau_s: float, length_m: float, v_cruise_m_s: float, t_accel_s: float, t_decel_s: float, out: np.ndarray
) -> int:  # pragma: no cover - compiled by numba (tested through min_jerk_profile)
    """:func:`min_jerk_profile` with the phase as its index in :data:`PHASES`; ``out`` (2,) receives (s, v)."""
    ta, td = t_accel_s, t_decel_s
    vc = v_cruise_m_s
    tc = length_m / vc - 0.5 * (ta + td)
    if tc < 0.0:
        vc = length_m / (0.5 * (ta + td))
        tc = 0.0
    if tau_s <= 0.0:
        out[0] = 0.0
        out[1] = 0.0
        return _ACCEL
    if tau_s < ta:
        out[0] = vc * ta * _smooth_int(tau_s / ta)
        out[1] = vc * _smooth(tau_s / ta)
        return _ACCEL
    s_a = 0.5 * vc * ta
    if tau_s < ta + tc:
        out[0] = s_a + vc * (tau_s - ta)
        out[1] = vc
        return _RAPID
    t_end = ta + tc + td
    if tau_s < t_end:
        u = (t_end - tau_s) / td
        out[0] = length_m - vc * td * _smooth_int(u)
        out[1] = vc * _smooth(u)
        return _DECEL
    out[0] = length_m
    out[1] = 0.0
    return _FINE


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
    out = np.empty(2)
    ph = _min_jerk.compiled()(float(tau_s), float(length_m), float(v_cruise_m_s), float(t_accel_s), float(t_decel_s), out)
    return float(out[0]), float(out[1]), PHASES[ph]


@kernel
def _segment(s: np.ndarray, prm: np.ndarray, v_axis_max: float) -> int:  # pragma: no cover - numba
    """Plan point along the straight segment ``s[_SEG0] -> s[_SEG1]`` at plan time ``s[_TAU]``:
    writes the planned position (m) and velocity (m/s) into ``s[_XPLAN]``, ``s[_VPLAN]``; returns the phase."""
    dx = s[_SEG1] - s[_SEG0]
    dy = s[_SEG1 + 1] - s[_SEG0 + 1]
    dz = s[_SEG1 + 2] - s[_SEG0 + 2]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    if length < 1e-9:
        for i in range(3):
            s[_XPLAN + i] = s[_SEG1 + i]
            s[_VPLAN + i] = 0.0
        return _FINE
    ux, uy, uz = dx / length, dy / length, dz / length
    vc = v_axis_max / max(abs(ux), abs(uy), abs(uz))
    sv = np.empty(2)
    phase = _min_jerk(s[_TAU], length, vc, prm[_P_TA], prm[_P_TD], sv)
    d, v = sv[0], sv[1]
    s[_XPLAN] = s[_SEG0] + d * ux
    s[_XPLAN + 1] = s[_SEG0 + 1] + d * uy
    s[_XPLAN + 2] = s[_SEG0 + 2] + d * uz
    s[_VPLAN] = v * ux
    s[_VPLAN + 1] = v * uy
    s[_VPLAN + 2] = v * uz
    return phase


@kernel
def _track(s: np.ndarray, prm: np.ndarray, tx: float, ty: float, tz: float, v_max: float, slow: float) -> None:  # pragma: no cover - numba
    """Move the plan point towards the target (m) smoothly (critically damped, speed-capped at ``v_max`` m/s)."""
    dt = prm[_P_DT]
    w = 2.0
    k = min(1.0, dt * 4.0)
    for i in range(3):
        t = tx if i == 0 else (ty if i == 1 else tz)
        err = t - s[_XPLAN + i]
        v_des = min(max(w * err, -v_max), v_max) * slow
        # first-order smoothing of the planned velocity keeps the plan C1
        vp = s[_VPLAN + i] + (v_des - s[_VPLAN + i]) * k
        s[_VPLAN + i] = vp
        s[_XPLAN + i] = s[_XPLAN + i] + vp * dt


@kernel
def _plan_kernel(
    s: np.ndarray, hist: np.ndarray, prm: np.ndarray, pos: np.ndarray, vel: np.ndarray, frc: np.ndarray,
    pretrain: bool, seen: np.ndarray,
) -> int:  # pragma: no cover - compiled by numba (tested through SimulatedOperator)
    """Perceive the robot with the reaction delay and advance the plan by one cycle.

    ``hist`` (3, L, 3) is the ring of the last ``L = delay + 1`` positions (m), velocities
    (m/s) and contact forces (N); the oldest (slot ``s[_HEAD]``) is what the operator perceives
    now, and ``pos``/``vel``/``frc`` (3,) replace it. ``seen`` (3, 3) receives the perceived
    triple. Returns ``phase + 4 * stage + 64 * event`` (:data:`PHASES`, :data:`STAGES`,
    ``_EV_*``: a pre-training pause or new stroke whose draws the caller makes).
    """
    h = int(s[_HEAD])
    for i in range(3):
        seen[0, i] = hist[0, h, i]
        seen[1, i] = hist[1, h, i]
        seen[2, i] = hist[2, h, i]
        hist[0, h, i] = pos[i]
        hist[1, h, i] = vel[i]
        hist[2, h, i] = frc[i]
    s[_HEAD] = (h + 1) % hist.shape[1]
    x0, x1, x2 = seen[0, 0], seen[0, 1], seen[0, 2]
    dt = prm[_P_DT]
    stage = int(s[_STAGE])
    # The plan waits for a robot that lags far behind (a person does not pull a target away).
    ex, ey, ez = s[_XPLAN] - x0, s[_XPLAN + 1] - x1, s[_XPLAN + 2] - x2
    if stage == _TRANSFER or stage == _STROKE:
        # only a robot *behind* the plan along the path makes the operator wait
        dx = s[_SEG1] - s[_SEG0]
        dy = s[_SEG1 + 1] - s[_SEG0 + 1]
        dz = s[_SEG1 + 2] - s[_SEG0 + 2]
        nd = math.sqrt(dx * dx + dy * dy + dz * dz)
        lag = max(0.0, (ex * dx + ey * dy + ez * dz) / nd) if nd > 1e-9 else 0.0
    else:
        lag = math.sqrt(ex * ex + ey * ey + ez * ez)
    slow = 1.0 / (1.0 + (lag / 0.015) ** 2)
    if pretrain:
        if stage == _STROKE:
            s[_TAU] += dt * slow
            phase = _segment(s, prm, s[_STROKE_VC])
            if phase == _FINE:
                s[_STAGE] = _PAUSE
                s[_STAGE_T0] = s[_T]
                return _FINE + 4 * _PAUSE + 64 * _EV_PAUSE
            return phase + 4 * _STROKE
        for i in range(3):
            s[_VPLAN + i] = 0.0
        if s[_T] - s[_STAGE_T0] > s[_PAUSE_S]:
            s[_SIGN] = -s[_SIGN]
            return _FINE + 4 * _PAUSE + 64 * _EV_STROKE
        return _FINE + 4 * _PAUSE
    f0, f1, f2 = seen[2, 0], seen[2, 1], seen[2, 2]
    f_c = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    in_contact = f_c > 1.0
    # Close-range vision: within a few cm of the hole the perceived hole converges to
    # the true one (time constant 0.7 s), up to the operator's visual residual.
    if math.hypot(x0 - s[_HOLE], x1 - s[_HOLE + 1]) < 0.03:
        n = math.hypot(s[_HOLE], s[_HOLE + 1])
        if n > prm[_P_VIS]:
            k = max(prm[_P_VIS] / n, math.exp(-dt / 0.7))
            s[_HOLE] = s[_HOLE] * k
            s[_HOLE + 1] = s[_HOLE + 1] * k
    # Contact cue: over the hole the rim pushes the peg towards the hole axis.
    if in_contact and x2 > -0.002:
        n_lat = math.hypot(f0, f1)
        if n_lat > 0.15 * f_c:
            s[_HOLE] = x0 + 0.002 * f0 / n_lat
            s[_HOLE + 1] = x1 + 0.002 * f1 / n_lat
        # a flat (vertical) contact says only "not over the hole"; vision keeps refining
    hover = prm[_P_HOVER]
    if stage == _TRANSFER:
        s[_TAU] += dt * slow
        s[_SEG1] = s[_HOLE]
        s[_SEG1 + 1] = s[_HOLE + 1]
        s[_SEG1 + 2] = hover
        phase = _segment(s, prm, prm[_P_CRUISE])
        if phase == _FINE:
            s[_STAGE] = _ALIGN
            s[_STAGE_T0] = s[_T]
            return _DECEL + 4 * _TRANSFER
        return phase + 4 * _TRANSFER
    if stage == _ALIGN:
        _track(s, prm, s[_HOLE], s[_HOLE + 1], hover, 0.006, slow)
        lat = math.hypot(x0 - s[_HOLE], x1 - s[_HOLE + 1])
        v0, v1, v2 = seen[1, 0], seen[1, 1], seen[1, 2]
        if lat < prm[_P_ALIGN] and math.sqrt(v0 * v0 + v1 * v1 + v2 * v2) < 0.002 and s[_T] - s[_STAGE_T0] > 0.5:
            s[_STAGE] = _DESCEND
            s[_STAGE_T0] = s[_T]
        return _FINE + 4 * _ALIGN
    if stage == _DESCEND or stage == _CONTACT:
        gx, gy, gz = s[_HOLE], s[_HOLE + 1], -(prm[_P_SUCCESS] + 0.005)
        if x2 < -0.001:
            gx, gy = x0, x1  # below the fixture top it can only be in the hole: push down
        if in_contact and f_c > prm[_P_CTARGET] and x2 > -0.002:
            stage = _CONTACT
            # Stop descending; hold where the robot is and regulate the press.
            s[_XPLAN + 2] = x2
            s[_VPLAN + 2] = 0.0
            _track(s, prm, gx, gy, x2, 0.004, slow)
            if s[_T] - s[_STAGE_T0] > 3.0:
                stage = _LIFT
                s[_STAGE_T0] = s[_T]
        else:
            stage = _DESCEND
            _track(s, prm, gx, gy, gz, prm[_P_DESCEND], slow)
        s[_STAGE] = stage
        return _FINE + 4 * stage
    # lift: back to the hover point, then align again
    _track(s, prm, s[_HOLE], s[_HOLE + 1], hover, 0.006, slow)
    if abs(x2 - hover) < 0.001:
        s[_STAGE] = _ALIGN
        s[_STAGE_T0] = s[_T]
    return _FINE + 4 * _LIFT


@kernel
def _force_kernel(
    s: np.ndarray, prm: np.ndarray, seen: np.ndarray, contact: bool, draw: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled by numba (tested through SimulatedOperator)
    """Hand force (3,) N into ``out`` from the plan in ``s`` and the perceived state ``seen``
    (3, 3), with ``draw`` (3,) standard normal numbers driving the motor noise (module docstring)."""
    dt = prm[_P_DT]
    s[_T] += dt
    decay = math.exp(-dt / 1.0)
    a = math.exp(-dt / 0.1)
    c = math.sqrt(1.0 - a * a)
    for i in range(3):
        err = s[_XPLAN + i] - seen[0, i]
        # Leaky integral: a persistent lag makes the operator push harder, slowly.
        s[_FINT + i] = s[_FINT + i] * decay + prm[_P_KI] * err * dt
        vp = s[_VPLAN + i]
        out[i] = prm[_P_DRIVE] * vp + prm[_P_K] * err + prm[_P_B] * (vp - seen[1, i]) + s[_FINT + i]
    if contact:
        # Regulate the press on the fixture: pull back when pressing harder than intended.
        out[2] = prm[_P_CGAIN] * (seen[2, 2] - prm[_P_CTARGET])
        s[_FINT + 2] = 0.0
    # signal-dependent, low-pass motor noise
    for i in range(3):
        sigma = prm[_P_FLOOR] + prm[_P_REL] * abs(out[i])
        nz = a * s[_NOISE + i] + c * sigma * draw[i]
        s[_NOISE + i] = nz
        out[i] = out[i] + nz
    n = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
    if n > prm[_P_FMAX]:
        k = prm[_P_FMAX] / n
        out[0] *= k
        out[1] *= k
        out[2] *= k


@kernel
def assembly_operator_step(
    buf: np.ndarray, pos: np.ndarray, vel: np.ndarray, frc: np.ndarray, out: np.ndarray
) -> int:  # pragma: no cover - compiled by numba (tested through SimulatedOperator)
    """One assembly-mode cycle (no pre-training events exist there): :func:`_plan_kernel`, then
    :func:`_force_kernel` with the contact regulation in the ``contact`` stage and the next
    standard-normal draw of the buffer, on the operator's flat buffer (layout ``_BUF_*``: state,
    parameters, perceived triple, draws, ring of ``L`` perceived states). ``out`` (3,) receives the
    hand force, N. Returns the code of :func:`_plan_kernel`, plus :data:`REFILL` when the draws
    are used up (the caller refills them before the next cycle)."""
    s = buf[:_BUF_PRM]
    prm = buf[_BUF_PRM:_BUF_SEEN]
    seen = buf[_BUF_SEEN:_BUF_DRAWS].reshape((3, 3))
    hist = buf[_BUF_HIST:].reshape((3, (buf.shape[0] - _BUF_HIST) // 9, 3))
    code = _plan_kernel(s, hist, prm, pos, vel, frc, False, seen)
    d = take_draw(buf, _BUF_DRAWS)
    _force_kernel(s, prm, seen, ((code >> 2) & 15) == _CONTACT, buf[d:d + 3], out)
    if buf[_BUF_DRAWS] == buf[_BUF_DRAWS + 1]:
        code |= REFILL
    return code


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


class OperatorOutput(NamedTuple):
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
        Finer internal stage, one of :data:`STAGES` (``transfer``, ``align``, ``descend``,
        ``contact``, ``lift``, ``stroke``, ``pause``).
    """

    force_n: np.ndarray
    phase: str
    x_plan_m: np.ndarray
    v_plan_m_s: np.ndarray
    stage: str


class SimulatedOperator(BufferViews):
    """A person guiding the robot through the assembly (or the X-axis pre-training strokes).

    The planner and the force law run as two compiled kernels per cycle (:func:`_plan_kernel`,
    :func:`_force_kernel`) on a state vector (layout ``_HOLE`` ... ``_HEAD``) and a ring of the
    perceived robot states; the generator's draws (motor noise, the pre-training strokes and
    pauses) are made here, in the order of the model.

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
        self._pretrain = mode == "pretrain"
        self.dt_s = config.control_cycle_s
        self.delay_cycles = max(0, int(round(params.reaction_delay_s / self.dt_s)))
        p = params
        n_hist = self.delay_cycles + 1
        self._buf = np.zeros(_BUF_HIST + 9 * n_hist)  # one buffer: one argument for a fused kernel
        prm = self._buf[_BUF_PRM:_BUF_SEEN]
        prm[_P_DT], prm[_P_VIS], prm[_P_CRUISE] = self.dt_s, p.visual_residual_m, p.cruise_fraction * config.v_max_m_s
        prm[_P_TA], prm[_P_TD] = p.t_accel_s, p.t_decel_s
        prm[_P_DRIVE], prm[_P_K], prm[_P_B], prm[_P_KI] = p.drive_gain_n_s_m, p.stiffness_n_m, p.damping_n_s_m, p.integral_gain_n_m_s
        prm[_P_FLOOR], prm[_P_REL], prm[_P_FMAX] = p.noise_floor_n, p.noise_rel, p.max_force_n
        prm[_P_HOVER], prm[_P_DESCEND] = p.hover_m, p.descend_m_s
        prm[_P_CTARGET], prm[_P_CGAIN], prm[_P_ALIGN] = p.contact_target_n, p.contact_gain, p.align_tol_m
        prm[_P_SUCCESS] = config.success_depth_m
        self._bind_views()
        self._zero3 = np.zeros(3)
        self._plan_fn = _plan_kernel.compiled()
        self._force_fn = _force_kernel.compiled()
        self._step_fn = assembly_operator_step.compiled()
        self.rng = np.random.default_rng(0)
        # the motor noise read a block ahead in assembly mode (its only draws there); pre-training
        # interleaves the strokes' uniform draws, so it draws per cycle
        self._draws = NormalDraws(self._buf, _BUF_DRAWS, self.rng) if not self._pretrain else None
        self.reset(np.array([-config.start_offset_m[0], -config.start_offset_m[1], config.start_offset_m[2]]))

    def _bind_views(self) -> None:
        """The named views of the flat buffer (also after a copy)."""
        b = self._buf
        self._s, self._prm = b[:_BUF_PRM], b[_BUF_PRM:_BUF_SEEN]
        self._seen = b[_BUF_SEEN:_BUF_DRAWS].reshape(3, 3)
        self._hist = b[_BUF_HIST:].reshape(3, -1, 3)  # position, velocity, contact force

    # ------------------------------------------------------------------ set-up
    def reset(self, position_m: np.ndarray, rng: np.random.Generator | None = None) -> None:
        """Start a trial with the robot at rest at ``position_m`` (3,), m; ``rng`` drives the noise."""
        if rng is not None and rng is not self.rng:
            self.rng = rng
            if self._draws is not None:
                self._draws.start(rng)
        p, s = self.params, self._s
        x0 = np.array(position_m, dtype=np.float64).reshape(3)
        s[:] = 0.0
        self._hist[:] = 0.0
        self._hist[0] = x0
        s[_HOLE : _HOLE + 3] = (p.perception_error_m[0], p.perception_error_m[1], 0.0)
        s[_XPLAN : _XPLAN + 3] = x0
        s[_X0 : _X0 + 3] = x0
        self._x0 = x0
        s[_SEG0 : _SEG0 + 3] = x0
        if self.mode == "assembly":
            s[_STAGE] = _TRANSFER
            s[_SEG1 : _SEG1 + 3] = (s[_HOLE], s[_HOLE + 1], p.hover_m)
        else:
            s[_STAGE] = _STROKE
            s[_SIGN] = 1.0
            self._new_stroke()

    def _new_stroke(self) -> None:
        """A stroke from the plan point (pre-training): amplitude and speed drawn, plan time 0."""
        s = self._s
        amp = float(self.rng.uniform(0.06, 0.12))
        s[_SEG0 : _SEG0 + 3] = s[_XPLAN : _XPLAN + 3]
        s[_SEG1 : _SEG1 + 3] = s[_XPLAN : _XPLAN + 3]
        s[_SEG1] = s[_X0] + (amp if s[_SIGN] > 0 else 0.0)
        s[_STROKE_VC] = float(self.rng.uniform(0.5, 1.0)) * self.params.cruise_fraction * self.config.v_max_m_s
        s[_TAU] = 0.0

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
        s = self._s
        if not self._pretrain:
            f = np.empty(3)
            code = self.step_into(position_m, velocity_m_s, contact_force_n, f)
            stage = (code >> 2) & 15
            return OperatorOutput(f, PHASES[code & 3], s[_XPLAN : _XPLAN + 3].copy(), s[_VPLAN : _VPLAN + 3].copy(),
                                  STAGES[stage])
        code = self._plan_fn(
            s, self._hist, self._prm, _f64_3(position_m), _f64_3(velocity_m_s),
            self._zero3 if contact_force_n is None else _f64_3(contact_force_n), self._pretrain, self._seen,
        )
        event, stage = code >> 6, (code >> 2) & 15
        if event == _EV_PAUSE:
            s[_PAUSE_S] = float(self.rng.uniform(0.3, 1.0))
        elif event == _EV_STROKE:
            self._new_stroke()
            s[_STAGE] = _STROKE
            s[_STAGE_T0] = s[_T]
        f = np.empty(3)
        self._force_fn(s, self._prm, self._seen, stage == _CONTACT, self.rng.standard_normal(3), f)
        return OperatorOutput(f, PHASES[code & 3], s[_XPLAN : _XPLAN + 3].copy(), s[_VPLAN : _VPLAN + 3].copy(), STAGES[stage])

    def step_into(
        self, position_m: np.ndarray, velocity_m_s: np.ndarray, contact_force_n: np.ndarray | None, out: np.ndarray
    ) -> int:
        """Assembly mode only: :meth:`step` writing the hand force (3,) N into ``out`` (float64) and
        returning the planner's code (phase ``code & 3`` in :data:`PHASES`, stage ``(code >> 2) & 15``
        in :data:`STAGES`) instead of building an :class:`OperatorOutput`."""
        if self._pretrain:
            raise RuntimeError("SimulatedOperator.step_into is for mode='assembly'; use step()")
        frc = self._zero3 if contact_force_n is None else _f64_3(contact_force_n)
        code = int(self._step_fn(self._buf, _f64_3(position_m), _f64_3(velocity_m_s), frc, out))
        if code & REFILL:
            self._draws.refill()  # type: ignore[union-attr]
        return code & (REFILL - 1)

    def fused_state(self) -> tuple[np.ndarray, NormalDraws | None]:
        """Assembly mode: ``(buf, draws)``, the flat buffer :func:`assembly_operator_step` advances and
        its motor-noise draws (which the caller refills when the step's code has :data:`REFILL`), for a
        caller that fuses the operator into its own compiled step."""
        return self._buf, self._draws

    @property
    def perceived_hole_m(self) -> np.ndarray:
        """Where the operator currently believes the hole is, shape (3,), m."""
        return self._s[_HOLE : _HOLE + 3].copy()


def _f64_3(x: np.ndarray) -> np.ndarray:
    """``x`` as a (3,) float64 array (itself when it already is one)."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (3,):
        return x
    return np.asarray(x, dtype=np.float64).reshape(3)
