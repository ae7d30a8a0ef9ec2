"""Calibration protocols: free guiding (section 2.1.1) and guiding at the assembly workstation.

:class:`WorkstationProtocol` (the default for calibration) has the person guide the robot over
the assembly task's own workspace; see its docstring. The rest of this docstring describes
:class:`FreeGuidingProtocol`.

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

from dataclasses import asdict, dataclass, replace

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
    """The robot during calibration: ``v = F / D``, clamped, with virtual walls.

    Parameters
    ----------
    config : ParticipantConfig
    damping_n_s_m : float, optional
        Admittance damping D, N s/m (default ``config.admittance_damping_n_s_m``).
    low_m, high_m : array of 3 float, optional
        Corners of the virtual walls, robot base frame, m (default: the workspace box).
    """

    def __init__(
        self,
        config: ParticipantConfig,
        damping_n_s_m: float | None = None,
        low_m: np.ndarray | None = None,
        high_m: np.ndarray | None = None,
    ) -> None:
        self.damping = float(config.admittance_damping_n_s_m if damping_n_s_m is None else damping_n_s_m)
        if not self.damping > 0:
            raise ValueError(f"AdmittanceRobot: damping_n_s_m must be > 0, got {damping_n_s_m}")
        self.v_max = config.v_max_m_s
        center = np.asarray(config.workspace_center_m, dtype=np.float64)
        half = np.asarray(config.workspace_half_extent_m, dtype=np.float64)
        self.low = center - half if low_m is None else np.asarray(low_m, dtype=np.float64)
        self.high = center + half if high_m is None else np.asarray(high_m, dtype=np.float64)

    def move(self, position_m: np.ndarray, force_n: np.ndarray, dt_s: float) -> np.ndarray:
        """New handle position after ``dt_s`` s under the measured force ``force_n`` (3,), N."""
        v = sanitize_velocity(np.asarray(force_n, dtype=np.float64) / self.damping, self.v_max).velocity_m_s
        v = np.where((position_m >= self.high) & (v > 0), 0.0, v)
        v = np.where((position_m <= self.low) & (v < 0), 0.0, v)
        return np.minimum(np.maximum(position_m + v * dt_s, self.low), self.high)


# ---------------------------------------------------------------------------- workstation
#: The protocols :meth:`Participant.simulate_session` knows.
PROTOCOLS: tuple[str, ...] = ("workstation", "free_guiding")


@dataclass(frozen=True)
class Workstation:
    """The assembly workstation as the calibrating person meets it (participant frame, m).

    The handle starts at ``start_m`` and the hole is at ``hole_m``; inserting takes the hand
    ``insert_depth_m`` below the hole. :meth:`peg_in_hole` places them the way the assembly
    environment maps its handle into the participant's workspace
    (``workspace_center + (p - midpoint(start, hole))``), so that calibration and task postures
    share one frame.

    Attributes
    ----------
    start_m, hole_m : tuple of 3 float
        Hand position at the task's start pose and above the hole, robot base frame, m.
    insert_depth_m : float
        How far below ``hole_m`` the hand goes when the peg is inserted, m.
    margin_m : float
        The calibration robot's virtual walls lie this far outside the task's box, m.
    admittance_damping_n_s_m : float
        Calibration admittance ``v = F / D`` (then clamped to +-0.02 m/s per axis): low enough
        that a moderate push (6 N at 300 N s/m) moves the hand across the workspace at full speed.
    hold_s, roam_s : tuple of 2 float
        Duration ranges of an isometric hold and of a free-roaming stretch, s.
    roam_probability : float
        Probability that free roaming follows a hold (otherwise the next sweep does).
    sweep_timeout_s : float
        A sweep that has not reached its waypoint by then ends anyway, s.
    gentle_push_n : float
        Weakest push of an isometric hold, N. Hold strengths are log-uniform between this and
        ``force_max_n`` (the task's fine alignment is done with pushes of a few newtons, so these
        must be well represented); sweep strengths are uniform in ``force_min_n``-``force_max_n``
        (moving the handle takes 10-20 N in the task).
    insertion_push_p : float
        Probability that a push of a hold reached at the hole or the insertion height is an
        **insertion push** (default 0: the protocol as issue 12 specified it, every hold push in
        a random direction). An insertion push presses down as the task's insertion does: z force
        log-uniform in ``insertion_push_n``, plus independent lateral corrections of s.d.
        ``insertion_lateral_n`` on x and y. A documented deviation (``docs/force.md``): the random
        directions almost never include a straight-down push at the insertion posture.
    insertion_push_n : tuple of 2 float
        Range of the downward force of an insertion push, N (the task: ~1.5 N aligning, ~10 N inserting).
    insertion_lateral_n : float
        Standard deviation of the lateral (x, y) force of an insertion push, N.
    """

    start_m: tuple[float, float, float]
    hole_m: tuple[float, float, float]
    insert_depth_m: float = 0.015
    margin_m: float = 0.02
    admittance_damping_n_s_m: float = 300.0
    hold_s: tuple[float, float] = (4.0, 10.0)
    roam_s: tuple[float, float] = (10.0, 25.0)
    roam_probability: float = 0.3
    sweep_timeout_s: float = 25.0
    gentle_push_n: float = 0.5
    insertion_push_p: float = 0.0
    insertion_push_n: tuple[float, float] = (1.0, 15.0)
    insertion_lateral_n: float = 1.0

    def __post_init__(self) -> None:
        for name in ("start_m", "hole_m"):
            v = getattr(self, name)
            if len(v) != 3 or not np.all(np.isfinite(v)):
                raise ValueError(f"Workstation.{name} must be 3 finite numbers, got {v}")
        if not self.insert_depth_m >= 0:
            raise ValueError(f"Workstation.insert_depth_m must be >= 0, got {self.insert_depth_m}")
        if not self.margin_m >= 0:
            raise ValueError(f"Workstation.margin_m must be >= 0, got {self.margin_m}")
        if not self.admittance_damping_n_s_m > 0:
            raise ValueError(f"Workstation.admittance_damping_n_s_m must be > 0, got {self.admittance_damping_n_s_m}")
        for name in ("hold_s", "roam_s"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"Workstation.{name} must satisfy 0 < low <= high, got {(lo, hi)}")
        if not 0 <= self.roam_probability <= 1:
            raise ValueError(f"Workstation.roam_probability must be in [0, 1], got {self.roam_probability}")
        if not self.sweep_timeout_s > 0:
            raise ValueError(f"Workstation.sweep_timeout_s must be > 0, got {self.sweep_timeout_s}")
        if not self.gentle_push_n > 0:
            raise ValueError(f"Workstation.gentle_push_n must be > 0, got {self.gentle_push_n}")
        if not 0 <= self.insertion_push_p <= 1:
            raise ValueError(f"Workstation.insertion_push_p must be in [0, 1], got {self.insertion_push_p}")
        lo, hi = self.insertion_push_n
        if not 0 < lo <= hi:
            raise ValueError(f"Workstation.insertion_push_n must satisfy 0 < low <= high, got {(lo, hi)}")
        if not self.insertion_lateral_n >= 0:
            raise ValueError(f"Workstation.insertion_lateral_n must be >= 0, got {self.insertion_lateral_n}")

    @classmethod
    def peg_in_hole(
        cls,
        workspace_center_m: tuple[float, float, float] | np.ndarray,
        start_offset_m: tuple[float, float, float] = (0.300, 0.200, 0.040),
        insert_depth_m: float = 0.015,
        **kwargs: float | tuple[float, float],
    ) -> Workstation:
        """The peg-in-hole workstation of section 4.1 centred on the person's workspace.

        ``start_offset_m`` = (Lx, Ly, Lz): the peg starts at (-Lx, -Ly, +Lz) from the hole, so
        the hand goes from ``center + 0.5 (-Lx, -Ly, Lz)`` to ``center - 0.5 (-Lx, -Ly, Lz)``.
        """
        c = np.asarray(workspace_center_m, dtype=np.float64)
        s = np.array([-start_offset_m[0], -start_offset_m[1], start_offset_m[2]], dtype=np.float64)
        start = c + 0.5 * s
        hole = c - 0.5 * s
        return cls(
            start_m=(float(start[0]), float(start[1]), float(start[2])),
            hole_m=(float(hole[0]), float(hole[1]), float(hole[2])),
            insert_depth_m=float(insert_depth_m),
            **kwargs,  # type: ignore[arg-type]
        )

    def task_box_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Corners (low, high) of the box the task's hand path spans (start, hole, inserted), m."""
        pts = np.array([self.start_m, self.hole_m, np.add(self.hole_m, (0.0, 0.0, -self.insert_depth_m))])
        return pts.min(axis=0), pts.max(axis=0)

    def walls_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Corners (low, high) of the calibration robot's virtual walls: task box plus margin, m."""
        low, high = self.task_box_m()
        return low - self.margin_m, high + self.margin_m

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly fields (recording metadata; the insertion-push fields only when used,
        so that recordings of the default protocol keep their metadata)."""
        d = asdict(self)
        if self.insertion_push_p == 0:
            for k in ("insertion_push_p", "insertion_push_n", "insertion_lateral_n"):
                d.pop(k)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


class WorkstationProtocol:
    """Calibration at the assembly workstation: the task's workspace, postures and forces.

    The person guides the robot over the task's workspace in three kinds of stretches:

    * **sweeps** between waypoints — the start pose, above the hole, the insertion height, or a
      random point of the task box — pushing towards the waypoint with forces of varying size
      (the direction wanders around the way to go);
    * **isometric holds** at the waypoint (the robot holds still): pushes of varied strength
      (up to ``config.force_max_n``) in random directions;
    * **free roaming** inside the task box (the free-guiding rule, with the box as workspace).

    The robot follows at the workstation's calibration admittance
    (:attr:`Workstation.admittance_damping_n_s_m`) within the task box plus a margin. After
    each :meth:`demand` call, :attr:`holding` says whether the robot is held still.

    Parameters
    ----------
    config : ParticipantConfig
    rng : numpy.random.Generator
    workstation : Workstation
    """

    #: Probabilities of the next sweep waypoint: start, hole, insertion height, random in the box.
    WAYPOINT_P: tuple[float, float, float, float] = (0.3, 0.25, 0.15, 0.3)

    def __init__(self, config: ParticipantConfig, rng: np.random.Generator, workstation: Workstation) -> None:
        self.config = config
        self.rng = rng
        self.ws = workstation
        low, high = workstation.task_box_m()
        self.box_low, self.box_high = low, high
        self.start = np.asarray(workstation.start_m, dtype=np.float64)
        self.hole = np.asarray(workstation.hole_m, dtype=np.float64)
        self.inserted = self.hole - np.array([0.0, 0.0, workstation.insert_depth_m])
        # free roaming re-uses the free-guiding rule with the task box as its workspace
        center = 0.5 * (low + high)
        half = np.maximum(0.5 * (high - low), 0.01)
        roam_cfg = replace(
            config,
            workspace_center_m=(float(center[0]), float(center[1]), float(center[2])),
            workspace_half_extent_m=(float(half[0]), float(half[1]), float(half[2])),
        )
        self._roamer = FreeGuidingProtocol(roam_cfg, rng)
        self._from = np.zeros(3)
        self._to = np.zeros(3)
        self._t0 = 0.0
        self._ramp = 0.0
        self._seg_end = 0.0
        self._wobble = np.zeros(3)
        self._last_t = 0.0
        self._tremor_hz = float(rng.uniform(8.0, 12.0))
        self._tremor_n = float(rng.uniform(0.05, 0.3))
        self._tremor_dir = rng.standard_normal(3)
        self._tremor_dir /= np.linalg.norm(self._tremor_dir)
        self.activity = "hold"
        self._activity_end = float(rng.uniform(*workstation.hold_s))
        self._waypoint = self.start.copy()
        self._waypoint_kind = 0
        #: The current hold was reached by a sweep to the hole or the insertion height.
        self._at_insertion = False
        self.holding = True
        #: Seconds spent in each activity (for the recording's metadata).
        self.time_in: dict[str, float] = {"sweep": 0.0, "hold": 0.0, "roam": 0.0}
        #: Planned seconds of insertion pushes (segments started; 0 unless ``insertion_push_p`` > 0).
        self.insertion_push_s = 0.0

    # -- helpers
    def _base(self, t: float) -> np.ndarray:
        if self._ramp <= 0:
            return self._to
        w = min_jerk((t - self._t0) / self._ramp)
        return self._from + w * (self._to - self._from)

    def _magnitude(self, low_n: float) -> float:
        """Hold strength: log-uniform in [low_n, force_max] (gentle pushes, as in fine alignment,
        as frequent per decade as strong ones), or a rest below 2 N."""
        cfg = self.config
        if self.rng.random() < cfg.rest_probability:
            return float(self.rng.uniform(0.0, 2.0))
        return float(np.exp(self.rng.uniform(np.log(low_n), np.log(cfg.force_max_n))))

    def _new_force(self, t: float, direction: np.ndarray, magnitude: float) -> None:
        cfg = self.config
        self._from = self._base(t).copy()
        self._to = magnitude * direction
        self._t0 = t
        self._ramp = float(self.rng.uniform(*cfg.ramp_s))
        self._seg_end = t + self._ramp + float(self.rng.uniform(*cfg.hold_s))

    def _pick_waypoint(self) -> None:
        rng = self.rng
        kinds = [k for k in range(4) if k != self._waypoint_kind or k == 3]
        p = np.array([self.WAYPOINT_P[k] for k in kinds])
        kind = int(kinds[int(rng.choice(len(kinds), p=p / p.sum()))])
        if kind == 0:
            wp = self.start + rng.normal(0.0, 0.01, 3)
        elif kind == 1:
            wp = self.hole + rng.normal(0.0, 0.01, 3)
        elif kind == 2:
            wp = self.inserted + np.append(rng.normal(0.0, 0.005, 2), 0.0)
        else:
            wp = rng.uniform(self.box_low, self.box_high)
        self._waypoint = np.minimum(np.maximum(wp, self.box_low), self.box_high)
        self._waypoint_kind = kind

    def _next_activity(self, t: float, hand_pos_m: np.ndarray) -> None:
        rng, ws = self.rng, self.ws
        if self.activity in ("sweep", "roam"):
            self._at_insertion = (self.activity == "sweep" and self._waypoint_kind in (1, 2)
                                  and float(np.linalg.norm(self._waypoint - hand_pos_m)) < 0.02)
            self.activity = "hold"
            self._activity_end = t + float(rng.uniform(*ws.hold_s))
        elif rng.random() < ws.roam_probability:
            self.activity = "roam"
            self._activity_end = t + float(rng.uniform(*ws.roam_s))
            self._roamer._from = self._base(t).copy()
            self._roamer._to = self._roamer._from.copy()
            self._roamer._end = t
            self._roamer._wobble = self._wobble.copy()
        else:
            self.activity = "sweep"
            self._pick_waypoint()
            self._activity_end = t + ws.sweep_timeout_s
        self._seg_end = t  # a new force segment starts now

    def _segment(self, t: float, hand_pos_m: np.ndarray) -> None:
        rng = self.rng
        ws = self.ws
        if self.activity == "hold" and self._at_insertion and ws.insertion_push_p > 0 and rng.random() < ws.insertion_push_p:
            lo, hi = ws.insertion_push_n
            down = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            f = np.append(rng.normal(0.0, ws.insertion_lateral_n, 2), -down)
            mag = float(np.linalg.norm(f))
            self._new_force(t, f / mag, mag)
            self.insertion_push_s += self._seg_end - t
        elif self.activity == "hold":
            d = rng.standard_normal(3)
            self._new_force(t, d / np.linalg.norm(d), self._magnitude(self.ws.gentle_push_n))
        else:  # sweep: towards the waypoint, the direction wandering around the way to go
            to_wp = self._waypoint - hand_pos_m
            d = to_wp / max(float(np.linalg.norm(to_wp)), 1e-9) + 0.5 * rng.standard_normal(3)
            mag = float(rng.uniform(self.config.force_min_n, self.config.force_max_n))  # moving: task-like pushes
            self._new_force(t, d / max(float(np.linalg.norm(d)), 1e-9), mag)

    def demand(self, t_s: float, hand_pos_m: np.ndarray) -> np.ndarray:
        """Intended hand force at ``t_s`` (s) with the hand at ``hand_pos_m`` (3,) m -> (3,) N."""
        pos = np.asarray(hand_pos_m, dtype=np.float64)
        dt = max(t_s - self._last_t, 0.0)
        self._last_t = t_s
        reached = self.activity == "sweep" and float(np.linalg.norm(self._waypoint - pos)) < 0.015
        if t_s >= self._activity_end or reached:
            self._next_activity(t_s, pos)
        self.time_in[self.activity] += dt
        self.holding = self.activity == "hold"
        if self.activity == "roam":
            f = self._roamer.demand(t_s, pos)
            # a later segment starts from the roamer's force and wander (no jump)
            self._to, self._ramp = self._roamer._base(t_s).copy(), 0.0
            self._wobble = self._roamer._wobble.copy()
            return f
        if t_s >= self._seg_end:
            self._segment(t_s, pos)
        base = self._base(t_s)
        rho = np.exp(-dt / WOBBLE_TAU_S)
        self._wobble = rho * self._wobble + np.sqrt(1 - rho * rho) * self.rng.standard_normal(3)
        sd = self.config.wobble_fraction * float(np.linalg.norm(base)) + 0.3
        tremor = self._tremor_n * np.sin(2 * np.pi * self._tremor_hz * t_s) * self._tremor_dir
        return base + sd * self._wobble + tremor
