"""Configuration of the collaborative peg-in-hole world (paper section 4.1).

One frozen dataclass, validated at construction: a geometry that cannot be assembled, a
control cycle that is not a whole multiple of the physics step, or a non-positive speed
limit is refused here, with a message naming the field, rather than deep inside a run.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

from myocollab.config import CONTROL_CYCLE_S, F_STOP_N, PHYSICS_STEP_S, V_MAX_M_S, _whole_multiple
from myocollab.rig import Rig

__all__ = ["AssemblyConfig", "RIG_FIELDS"]

#: The fields of :class:`AssemblyConfig` that come from the :class:`~myocollab.rig.Rig`.
RIG_FIELDS: tuple[str, ...] = ("physics_dt_s", "control_cycle_s", "v_max_m_s", "f_stop_n")
#: The same facts as rig fields.
RIG_CHECKED: tuple[str, ...] = (
    "timing.physics_step_s", "timing.control_cycle_s", "limits.v_max_m_s", "limits.f_stop_n",
)


@dataclass(frozen=True)
class AssemblyConfig:
    """Geometry, servo, timing and task rules of the assembly world.

    Attributes
    ----------
    physics_dt_s : float
        MuJoCo time step, s (<= 2 ms; ``implicitfast`` integrator).
    control_cycle_s : float
        Control cycle, s (paper: 50 ms); a whole multiple of ``physics_dt_s``.
    peg_diameter_m : float
        Peg diameter, m (paper: 9.98 mm). The peg is a capsule: its hemispherical tip stands
        in for the chamfer of a machined peg.
    hole_diameter_m : float
        Hole diameter, m (paper: 11.03 mm); must exceed the peg diameter.
    hole_depth_m : float
        Depth of the hole, m (>= 20 mm so that a 10 mm insertion fits with margin).
    start_offset_m : tuple of float
        (Lx, Ly, Lz): start of the peg tip relative to the hole's top centre, m. The peg starts
        at ``(-Lx, -Ly, +Lz)`` from the hole (paper: 300, 200, 40 mm).
    v_max_m_s : float
        Per-axis velocity limit, m/s (C1 of Eq. 17).
    servo_bandwidth_hz : float
        Natural frequency of the robot's position servo that executes the integrated velocity
        command, Hz. Sets how far the achieved velocity lags the commanded one.
    servo_damping_ratio : float
        Damping ratio of that servo (1 = critically damped).
    accel_limit_m_s2 : float
        Largest change of the commanded velocity per second, m/s^2 (the robot controller's
        trajectory generator); applied per control cycle.
    carriage_mass_kg : float
        Moving mass of the end effector with the peg, kg (gravity-compensated).
    friction : float
        Sliding friction coefficient between peg and fixture.
    contact_timeconst_s : float
        MuJoCo contact ``solref`` time constant, s (>= 2 physics steps for stability).
    n_ring_boxes : int
        Number of boxes whose inner faces approximate the round hole (a regular polygon whose
        inscribed circle is the hole).
    success_depth_m : float
        Insertion depth counted as assembled, m (paper: 10 mm).
    time_limit_s : float
        Trial length after which the attempt fails, s (paper: 30 s).
    f_stop_n : float
        Peg-fixture contact force that stops the trial at once (paper: 50 N).
    force_sensor_noise_n : float
        Standard deviation of the force-sensor noise on the ``force_path="true"`` route, N.
    stop_on_estimated_force : bool
        Also stop (safety stop, failed trial) when the force the controller sees exceeds
        ``f_stop_n``, as the runtime safety layer does with an implausible estimate.
    """

    physics_dt_s: float = PHYSICS_STEP_S
    control_cycle_s: float = CONTROL_CYCLE_S
    peg_diameter_m: float = 0.00998
    hole_diameter_m: float = 0.01103
    hole_depth_m: float = 0.025
    start_offset_m: tuple[float, float, float] = (0.300, 0.200, 0.040)
    v_max_m_s: float = V_MAX_M_S
    servo_bandwidth_hz: float = 10.0
    servo_damping_ratio: float = 1.0
    accel_limit_m_s2: float = 0.4
    carriage_mass_kg: float = 4.0
    friction: float = 0.3
    contact_timeconst_s: float = 0.004
    n_ring_boxes: int = 16
    success_depth_m: float = 0.010
    time_limit_s: float = 30.0
    f_stop_n: float = F_STOP_N
    force_sensor_noise_n: float = 0.3
    stop_on_estimated_force: bool = True

    def __post_init__(self) -> None:
        def need(ok: bool, msg: str) -> None:
            if not ok:
                raise ValueError(f"AssemblyConfig.{msg}")

        need(
            0 < self.physics_dt_s <= PHYSICS_STEP_S,
            f"physics_dt_s must be in (0, {PHYSICS_STEP_S:g}] s, got {self.physics_dt_s}",
        )
        need(self.control_cycle_s > 0, f"control_cycle_s must be > 0, got {self.control_cycle_s}")
        need(
            self.control_cycle_s >= self.physics_dt_s
            and _whole_multiple(self.control_cycle_s, self.physics_dt_s),
            f"control_cycle_s ({self.control_cycle_s:g} s) must be a whole multiple of "
            f"physics_dt_s ({self.physics_dt_s:g} s)",
        )
        need(self.peg_diameter_m > 0, f"peg_diameter_m must be > 0, got {self.peg_diameter_m}")
        need(
            self.hole_diameter_m > self.peg_diameter_m,
            f"hole_diameter_m ({self.hole_diameter_m * 1e3:.3f} mm) must exceed peg_diameter_m "
            f"({self.peg_diameter_m * 1e3:.3f} mm): the clearance would be "
            f"{(self.hole_diameter_m - self.peg_diameter_m) * 1e3:.3f} mm and the peg cannot enter",
        )
        need(self.hole_depth_m >= 0.020, f"hole_depth_m must be >= 0.020 m, got {self.hole_depth_m}")
        need(
            0 < self.success_depth_m < self.hole_depth_m,
            f"success_depth_m must be in (0, hole_depth_m={self.hole_depth_m}), got {self.success_depth_m}",
        )
        need(len(self.start_offset_m) == 3, f"start_offset_m must have 3 values, got {self.start_offset_m}")
        need(self.start_offset_m[2] > 0, f"start_offset_m[2] (Lz) must be > 0 m, got {self.start_offset_m[2]}")
        need(self.v_max_m_s > 0, f"v_max_m_s must be > 0, got {self.v_max_m_s}")
        need(self.servo_bandwidth_hz > 0, f"servo_bandwidth_hz must be > 0, got {self.servo_bandwidth_hz}")
        need(
            self.servo_bandwidth_hz * self.physics_dt_s < 0.1,
            f"servo_bandwidth_hz ({self.servo_bandwidth_hz} Hz) is too high for physics_dt_s "
            f"({self.physics_dt_s} s): keep bandwidth * dt < 0.1",
        )
        need(self.servo_damping_ratio > 0, f"servo_damping_ratio must be > 0, got {self.servo_damping_ratio}")
        need(self.accel_limit_m_s2 > 0, f"accel_limit_m_s2 must be > 0, got {self.accel_limit_m_s2}")
        need(self.carriage_mass_kg > 0, f"carriage_mass_kg must be > 0, got {self.carriage_mass_kg}")
        need(self.friction >= 0, f"friction must be >= 0, got {self.friction}")
        need(
            self.contact_timeconst_s >= 2 * self.physics_dt_s,
            f"contact_timeconst_s ({self.contact_timeconst_s} s) must be >= 2 * physics_dt_s "
            f"({2 * self.physics_dt_s} s) for a stable contact",
        )
        need(self.n_ring_boxes >= 8, f"n_ring_boxes must be >= 8, got {self.n_ring_boxes}")
        need(self.time_limit_s > 0, f"time_limit_s must be > 0, got {self.time_limit_s}")
        need(self.f_stop_n > 0, f"f_stop_n must be > 0, got {self.f_stop_n}")
        need(self.force_sensor_noise_n >= 0, f"force_sensor_noise_n must be >= 0, got {self.force_sensor_noise_n}")

    @property
    def n_substeps(self) -> int:
        """Physics steps per control cycle."""
        return int(round(self.control_cycle_s / self.physics_dt_s))

    @property
    def clearance_m(self) -> float:
        """Radial clearance between peg and hole, m."""
        return 0.5 * (self.hole_diameter_m - self.peg_diameter_m)

    @property
    def max_cycles(self) -> int:
        """Control cycles in one trial (the time limit)."""
        return int(round(self.time_limit_s / self.control_cycle_s))

    # ------------------------------------------------------------------ the rig
    @classmethod
    def from_rig(cls, rig: Rig, **world: Any) -> AssemblyConfig:
        """The world of ``rig``: its physics step, control cycle, velocity limit and force stop.

        ``world`` sets the other fields (geometry, servo, task rules); the four rig fields
        cannot be given here (they come from the rig only).
        """
        clash = sorted(set(world) & set(RIG_FIELDS))
        if clash:
            raise ValueError(f"AssemblyConfig.from_rig: {clash} come from the rig; build another Rig instead")
        t, lim = rig.timing, rig.limits
        return cls(physics_dt_s=t.physics_step_s, control_cycle_s=t.control_cycle_s, v_max_m_s=lim.v_max_m_s,
                   f_stop_n=lim.f_stop_n, **world)

    def check_rig(self, rig: Rig) -> None:
        """Refuse a ``rig`` whose physics step, cycle, velocity limit or force stop differ from this world's.

        Raises ``myocollab.rig.RigMismatch`` naming each differing field with both values.
        """
        mine = Rig(
            replace(rig.timing, physics_step_s=self.physics_dt_s, control_cycle_s=self.control_cycle_s),
            replace(rig.limits, v_max_m_s=self.v_max_m_s, f_stop_n=self.f_stop_n),
            rig.participant,
        )
        rig.check(mine, what="AssemblyConfig", parts=RIG_CHECKED)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable copy of the fields."""
        d = asdict(self)
        d["start_offset_m"] = list(self.start_offset_m)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> AssemblyConfig:
        """Inverse of :meth:`to_dict`; unknown keys are refused."""
        known = set(cls.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"AssemblyConfig: unknown field(s) {sorted(unknown)}")
        kw = dict(d)
        if "start_offset_m" in kw:
            kw["start_offset_m"] = tuple(float(v) for v in kw["start_offset_m"])
        return cls(**kw)
