"""MuJoCo physics of the collaborative peg-in-hole task (paper section 4.1, Figure 8).

A Cartesian end effector with three slide joints carries a peg of 9.98 mm diameter over a
fixture with a round hole of 11.03 mm. The robot is commanded in velocity, the way industrial
controllers take speed commands: each control cycle the requested velocity is approached at a
bounded acceleration (the controller's trajectory generator), integrated into a reference
position (MuJoCo ``integrator`` actuator dynamics), and tracked by a stiff position servo of
finite bandwidth (``kp = m w^2``, ``kv = 2 zeta w m``). So the achieved velocity lags the
command, and a peg pushed against the fixture builds up force as the reference runs ahead:
a controller that keeps pushing into a jam exceeds the 50 N safety limit within about a second.

The hole is a regular polygon of ``n_ring_boxes`` box faces whose inscribed circle has the
hole's diameter, so the narrowest gap is exactly the specified clearance. Only peg-fixture
pairs collide. The contact force is read from MuJoCo's contacts (``mj_contactForce``) after
every physics step; a control cycle reports the largest net force magnitude it saw.

Coordinates: world frame = robot base frame, metres; the hole's top centre is the origin and
the fixture top is the plane z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from myocollab.sim.assembly.config import AssemblyConfig

__all__ = ["AssemblyPhysics", "CycleResult", "build_model_xml"]

_NO_CONTACT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)

#: Radial length of each ring box and the fixture's outer half-width beyond the hole, m.
_RING_LEN_M = 0.030
#: Half-width of the square fixture plate, m, and inner half-width of its frame around the ring.
_FIXTURE_HALF_M = 0.15
_FRAME_INNER_M = 0.024
#: Peg length above the tip, m.
_PEG_LEN_M = 0.060


def build_model_xml(config: AssemblyConfig) -> str:
    """MJCF text of the world for ``config`` (see the module docstring for the layout)."""
    c = config
    r_peg = 0.5 * c.peg_diameter_m
    r_hole = 0.5 * c.hole_diameter_m
    depth = c.hole_depth_m
    lx, ly, lz = c.start_offset_m
    start = (-lx, -ly, lz)
    w = 2.0 * math.pi * c.servo_bandwidth_hz
    m_total = c.carriage_mass_kg
    m_small = 0.01 * m_total
    m_peg = m_total - 2 * m_small
    kp = m_total * w * w
    kv = 2.0 * c.servo_damping_ratio * w * m_total
    n = c.n_ring_boxes
    half_w = (r_hole + _RING_LEN_M) * math.tan(math.pi / n) * 1.05
    boxes = []
    for k in range(n):
        th = 2.0 * math.pi * k / n
        rc = r_hole + 0.5 * _RING_LEN_M
        boxes.append(
            f'<geom name="ring{k}" class="fixture" type="box" size="{0.5 * _RING_LEN_M} {half_w} {0.5 * depth}" '
            f'pos="{rc * math.cos(th):.6f} {rc * math.sin(th):.6f} {-0.5 * depth}" '
            f'euler="0 0 {th:.6f}"/>'
        )
    outer = r_hole + _RING_LEN_M
    # A square plate around the ring so that the fixture top is wide (no way around it).
    fi, fo = _FRAME_INNER_M, _FIXTURE_HALF_M
    mid, half = 0.5 * (fi + fo), 0.5 * (fo - fi)
    frame = "".join(
        f'<geom name="plate{i}" class="fixture" type="box" size="{sx} {sy} {0.5 * depth}" '
        f'pos="{px} {py} {-0.5 * depth}"/>'
        for i, (sx, sy, px, py) in enumerate(
            [(half, fo, mid, 0.0), (half, fo, -mid, 0.0), (fi, half, 0.0, mid), (fi, half, 0.0, -mid)]
        )
    )
    # Joint ranges: generous around the start-to-hole box, the peg may go 5 mm past the
    # bottom of the hole only if the fixture were missing.
    rng_x = (min(0.0, lx) - 0.1, max(0.0, lx) + 0.1)
    rng_y = (min(0.0, ly) - 0.1, max(0.0, ly) + 0.1)
    rng_z = (-(lz + depth + 0.005), 0.1)
    cone_solref = f"{c.contact_timeconst_s} 1"
    half_peg = 0.5 * (_PEG_LEN_M - 2 * r_peg)
    return f"""
<mujoco model="myocollab_peg_in_hole">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{c.physics_dt_s}" integrator="implicitfast" gravity="0 0 0"/>
  <visual><global offwidth="640" offheight="480"/><quality shadowsize="1024"/></visual>
  <default>
    <default class="fixture">
      <geom contype="0" conaffinity="1" friction="{c.friction} 0.005 0.0001" solref="{cone_solref}"
            solimp="0.95 0.99 0.0005" rgba="0.55 0.58 0.62 1"/>
    </default>
    <joint type="slide" damping="0" armature="0"/>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.9 0.9 0.9" rgb2="0.8 0.8 0.8"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 -0.3 0.8" dir="0 0.3 -0.8" diffuse="0.8 0.8 0.8"/>
    <camera name="overview" pos="{-0.5 * lx + 0.05} {-0.5 * ly - 0.45} 0.30" xyaxes="1 0 0 0 0.55 0.83"/>
    <camera name="hole" pos="0.0 -0.08 0.05" xyaxes="1 0 0 0 0.5 0.87"/>
    <geom name="floor" type="plane" size="1 1 0.01" pos="0 0 {-depth - 0.01}" material="grid" contype="0" conaffinity="0"/>
    <body name="fixture">
      {"".join(boxes)}
      <geom name="fixture_bottom" class="fixture" type="box" size="{outer} {outer} 0.005" pos="0 0 {-depth - 0.005}"/>
      {frame}
    </body>
    <body name="carriage_x" pos="{start[0]} {start[1]} {start[2]}">
      <joint name="x" axis="1 0 0" range="{rng_x[0]} {rng_x[1]}"/>
      <inertial pos="0 0 0" mass="{m_small}" diaginertia="1e-4 1e-4 1e-4"/>
      <body name="carriage_y">
        <joint name="y" axis="0 1 0" range="{rng_y[0]} {rng_y[1]}"/>
        <inertial pos="0 0 0" mass="{m_small}" diaginertia="1e-4 1e-4 1e-4"/>
        <body name="peg">
          <joint name="z" axis="0 0 1" range="{rng_z[0]} {rng_z[1]}"/>
          <!-- The robot compensates gravity: the world has none (cheaper than gravcomp). -->
          <geom name="peg" type="capsule" size="{r_peg} {half_peg}" pos="0 0 {r_peg + half_peg}"
                mass="{m_peg}" contype="1" conaffinity="0" rgba="0.85 0.55 0.2 1"/>
          <geom name="handle" type="box" size="0.02 0.02 0.01" pos="0 0 {_PEG_LEN_M + 0.01}"
                contype="0" conaffinity="0" mass="0.001" rgba="0.2 0.3 0.8 1"/>
          <site name="peg_tip" pos="0 0 0" size="0.001"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="servo_x" joint="x" dyntype="integrator" gaintype="fixed" gainprm="{kp}"
             biastype="affine" biasprm="0 {-kp} {-kv}" actlimited="true" actrange="{rng_x[0]} {rng_x[1]}" actearly="true"/>
    <general name="servo_y" joint="y" dyntype="integrator" gaintype="fixed" gainprm="{kp}"
             biastype="affine" biasprm="0 {-kp} {-kv}" actlimited="true" actrange="{rng_y[0]} {rng_y[1]}" actearly="true"/>
    <general name="servo_z" joint="z" dyntype="integrator" gaintype="fixed" gainprm="{kp}"
             biastype="affine" biasprm="0 {-kp} {-kv}" actlimited="true" actrange="{rng_z[0]} {rng_z[1]}" actearly="true"/>
  </actuator>
</mujoco>
"""


@dataclass(frozen=True)
class CycleResult:
    """What one control cycle of physics produced.

    Attributes
    ----------
    contact_force_max_n : float
        Largest net peg-fixture contact force magnitude over the cycle's physics steps, N.
    contact_force_mean_n : ndarray, shape (3,), N
        Net contact force on the peg averaged over the cycle (world frame).
    velocity_mean_m_s : ndarray, shape (3,), m/s
        Displacement of the peg tip over the cycle divided by the cycle length.
    """

    contact_force_max_n: float
    contact_force_mean_n: np.ndarray
    velocity_mean_m_s: np.ndarray


class AssemblyPhysics:
    """The MuJoCo world with dm_control-style named quantities.

    Parameters
    ----------
    config : AssemblyConfig
        Geometry, servo and timing.

    Notes
    -----
    :meth:`step_cycle` holds a velocity command for one control cycle. Randomness: none; the
    physics is deterministic given the command sequence.
    """

    def __init__(self, config: AssemblyConfig | None = None) -> None:
        self.config = config if config is not None else AssemblyConfig()
        self.model = mujoco.MjModel.from_xml_string(build_model_xml(self.config))
        self.data = mujoco.MjData(self.model)
        self._peg_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "peg")
        self._start = np.array(
            [-self.config.start_offset_m[0], -self.config.start_offset_m[1], self.config.start_offset_m[2]]
        )
        self._r_hole = 0.5 * self.config.hole_diameter_m
        self._dv_step = self.config.accel_limit_m_s2 * self.config.physics_dt_s
        self._buf6 = np.zeros(6)
        #: Distance within which a contact may occur during one cycle, m.
        self._margin_m = 0.003 + 2.0 * self.config.v_max_m_s * self.config.control_cycle_s
        self._reach_m = _FIXTURE_HALF_M + 0.5 * self.config.peg_diameter_m + self._margin_m
        self._v_ref = np.zeros(3)
        self._last = CycleResult(0.0, np.zeros(3), np.zeros(3))
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, position_m: np.ndarray | None = None) -> None:
        """Put the peg tip at rest at the start pose (or at ``position_m``, shape (3,), m)."""
        mujoco.mj_resetData(self.model, self.data)
        if position_m is not None:
            q = np.asarray(position_m, dtype=np.float64) - self._start
            self.data.qpos[:] = q
            self.data.act[:] = q
        self._v_ref[:] = 0.0
        self._last = CycleResult(0.0, np.zeros(3), np.zeros(3))
        mujoco.mj_forward(self.model, self.data)

    @property
    def time_s(self) -> float:
        """Physics clock, s."""
        return float(self.data.time)

    @property
    def start_position_m(self) -> np.ndarray:
        """Peg-tip start position, shape (3,), m."""
        return self._start.copy()

    def position_m(self) -> np.ndarray:
        """Peg-tip position in the base frame, shape (3,), m (the hole's top centre is 0)."""
        return self._start + self.data.qpos

    def velocity_m_s(self) -> np.ndarray:
        """Instantaneous peg velocity, shape (3,), m/s."""
        return self.data.qvel.copy()

    def reference_velocity_m_s(self) -> np.ndarray:
        """Velocity the servo is currently asked to track (after the acceleration limit), (3,), m/s."""
        return self._v_ref.copy()

    def peg_tip_to_hole_m(self) -> np.ndarray:
        """Vector from the peg tip to the hole's top centre, shape (3,), m."""
        return -self.position_m()

    def lateral_error_m(self) -> float:
        """XY distance between the peg axis and the hole axis, m (Eq. 29 when the peg is at rest)."""
        p = self.position_m()
        return float(math.hypot(p[0], p[1]))

    def insertion_depth_m(self) -> float:
        """How far the peg tip is below the fixture top inside the hole, m (0 when not in it)."""
        x, y, z = self.position_m().tolist()
        return self.depth_at(x, y, z)

    def depth_at(self, x: float, y: float, z: float) -> float:
        """:meth:`insertion_depth_m` for a peg tip at ``(x, y, z)``, m."""
        if z >= 0.0 or math.hypot(x, y) > self._r_hole:
            return 0.0
        return -z

    def contact_force_n(self) -> float:
        """Largest net peg-fixture contact force magnitude of the last control cycle, N."""
        return self._last.contact_force_max_n

    def contact_force_vector_n(self) -> np.ndarray:
        """Net contact force on the peg, averaged over the last control cycle, shape (3,), N."""
        return self._last.contact_force_mean_n.copy()

    def contact_force_now_n(self) -> np.ndarray:
        """Net contact force on the peg at the current physics step, shape (3,), N (world frame)."""
        d = self.data
        total = np.zeros(3)
        for i in range(d.ncon):
            con = d.contact[i]
            mujoco.mj_contactForce(self.model, d, i, self._buf6)
            f_world = con.frame.reshape(3, 3).T @ self._buf6[:3]
            # The contact normal points from geom1 to geom2: geom2 is pushed along it.
            total += f_world if con.geom2 == self._peg_geom else -f_world
        return total

    # ------------------------------------------------------------------ stepping
    def _contact_possible(self, margin_m: float) -> bool:
        """Could the peg touch the fixture within one cycle? (conservative box test)"""
        q, s0 = self.data.qpos, self._start
        if s0[2] + q[2] >= margin_m:
            return False
        return abs(s0[0] + q[0]) < self._reach_m and abs(s0[1] + q[1]) < self._reach_m

    def step_cycle(self, velocity_cmd_m_s: np.ndarray) -> CycleResult:
        """Hold a velocity command for one control cycle.

        Parameters
        ----------
        velocity_cmd_m_s : ndarray, shape (3,), m/s
            Command, assumed already sanitised by the caller (:func:`myocollab.safety.sanitize_velocity`).

        Returns
        -------
        CycleResult
            Peak and mean contact force and mean velocity of the cycle.
        """
        m, d = self.model, self.data
        cmd = np.asarray(velocity_cmd_m_s, dtype=np.float64)
        cfg = self.config
        n = cfg.n_substeps
        p0 = d.qpos.copy()
        f_max = 0.0
        f_sum = np.zeros(3)
        # Acceleration limit: the reference velocity moves in a straight line (in velocity
        # space) towards the command, its fastest axis at the limit, over k_ramp steps.
        v_from = self._v_ref
        diff = cmd - v_from
        dmax = max(abs(float(diff[0])), abs(float(diff[1])), abs(float(diff[2])))
        k_full = int(math.ceil(dmax / self._dv_step - 1e-9))  # steps to reach the command
        k_ramp = min(n, k_full)  # of which in this cycle
        v_end = cmd.copy() if k_ramp == k_full else v_from + diff * (k_ramp / k_full)
        self._v_ref = v_end
        if d.ncon == 0 and not self._contact_possible(self._margin_m):
            # Free space for the whole cycle: no contact can occur, so collision detection is
            # switched off and the steps run in C. The ramp is applied as its mean over the
            # ramp steps, which gives the exact reference position at the end of the ramp.
            m.opt.disableflags |= _NO_CONTACT
            try:
                if k_ramp > 0:
                    d.ctrl[:] = v_from + diff * ((k_ramp + 1) / (2.0 * k_full))
                    mujoco.mj_step(m, d, nstep=k_ramp)
                if k_ramp < n:
                    d.ctrl[:] = cmd
                    mujoco.mj_step(m, d, nstep=n - k_ramp)
            finally:
                m.opt.disableflags &= ~_NO_CONTACT
        else:
            for k in range(n):
                d.ctrl[:] = v_from + diff * ((k + 1) / k_full) if k < k_ramp else cmd
                mujoco.mj_step(m, d)
                if d.ncon:
                    f = self.contact_force_now_n()
                    f_sum += f
                    fm = math.sqrt(float(f @ f))
                    if fm > f_max:
                        f_max = fm
        d.ctrl[:] = v_end
        self._last = CycleResult(f_max, f_sum / n, (d.qpos - p0) / cfg.control_cycle_s)
        return self._last

    def hold(self) -> None:
        """Stop at once: zero the velocity reference and freeze the servo at the current pose."""
        self._v_ref[:] = 0.0
        self.data.ctrl[:] = 0.0
        self.data.act[:] = self.data.qpos
