"""The light 4-DoF arm: analytic kinematics, posture-dependent moment arms, Hill-type strength.

A right arm with a 3-DoF shoulder (Euler angles measured by the upper-arm IMU) and a 1-DoF
elbow (the goniometer), upper arm and forearm as rigid links, 15 lumped muscles of which six
lie under the electrodes (``config.MUSCLE_NAMES``) and nine are unrecorded synergists. Fast
enough (tens of microseconds per posture) to drive the closed loop at 1 kHz.

Frames (see also ``docs/participant.md``)
-----------------------------------------
Thorax frame T: origin at the right shoulder centre, x forward, y to the person's left, z up.
The person faces the robot, so T is turned 180 deg about z against the robot base frame and
its origin sits at :data:`~myocollab.sim.participant.base.SHOULDER_IN_BASE_M`.

Joint coordinates q = (elbow, shoulder_x, shoulder_y, shoulder_z), rad:

* ``elbow``      elbow flexion, 0 = fully extended, positive = flexion;
* ``shoulder_x`` abduction (positive moves the arm away from the body, sideways);
* ``shoulder_y`` flexion (positive moves the arm forward and up);
* ``shoulder_z`` internal (medial) rotation of the humerus about its long axis.

The humerus orientation is ``R_sh = Ry(-shoulder_y) @ Rx(-shoulder_x) @ Rz(shoulder_z)``
(intrinsic Y-X-Z; gimbal lock only at +-90 deg abduction, outside the workspace). At q = 0 the
arm hangs straight down; the elbow flexes the forearm forward in the humerus' x-z plane.

Generalised joint torques are conjugate to q (``tau = R(q) @ f``, ``tau = J(q).T @ F``), so the
moment arms below are per generalised coordinate; they follow the anatomical actions and
magnitudes reported in the sources cited per muscle in ``MUSCLES``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from myocollab.config import MUSCLE_NAMES
from myocollab.jit import kernel
from myocollab.sim.participant.base import R_BASE_FROM_THORAX, SHOULDER_IN_BASE_M

G_M_S2: float = 9.81
_FLIP = np.asarray(R_BASE_FROM_THORAX)
DEG = np.pi / 180.0

#: Neutral posture at which the shoulder moment arms of ``MUSCLES`` are given, rad
#: (elbow 80 deg, abduction 15 deg, flexion 30 deg, internal rotation 20 deg).
Q_NEUTRAL = np.array([80.0, 15.0, 30.0, 20.0]) * DEG
Q_NEUTRAL.setflags(write=False)

#: Joint limits (low, high) per coordinate, rad; IK results are clipped to them.
Q_LIMITS = np.array([[0.0, 150.0], [-30.0, 120.0], [-50.0, 170.0], [-80.0, 90.0]]) * DEG
Q_LIMITS.setflags(write=False)
_Q_LO = Q_LIMITS[:, 0].copy()
_Q_HI = Q_LIMITS[:, 1].copy()


@dataclass(frozen=True)
class MuscleSpec:
    """Nominal parameters of one lumped muscle (a 50th-percentile adult male).

    Attributes
    ----------
    name : str
    fmax_n : float
        Maximum isometric force, N (Holzbaur et al. 2005, Table 1; heads summed when lumped).
    fiber_m : float
        Optimal fibre length, m (Holzbaur et al. 2005).
    elbow : tuple of float or None
        ``(r_extended_m, r_peak_m, angle_peak_deg)`` of the elbow-flexion moment arm
        (Murray et al. 1995); None when the muscle does not cross the elbow.
    shoulder : tuple of 3 float
        Moment arms at ``Q_NEUTRAL`` about (abduction, flexion, internal rotation), m
        (Ackland et al. 2008; Kuechle et al. 1997; Holzbaur et al. 2005).
    shoulder_slope : tuple of 3 float
        Change of each shoulder moment arm with its own coordinate, m/rad (the direction of
        the change follows Ackland et al. 2008, e.g. the middle deltoid's abduction arm grows
        with abduction, the pectoralis major loses flexion leverage as the arm rises).
    """

    name: str
    fmax_n: float
    fiber_m: float
    elbow: tuple[float, float, float] | None
    shoulder: tuple[float, float, float]
    shoulder_slope: tuple[float, float, float] = (0.0, 0.0, 0.0)


#: The 15 lumped muscles. The first six are the recorded ones in EMG channel order.
MUSCLES: tuple[MuscleSpec, ...] = (
    # recorded ---------------------------------------------------------------------------
    MuscleSpec("biceps", 1059.9, 0.124, (0.020, 0.042, 95.0), (0.004, 0.012, 0.002)),
    MuscleSpec("triceps", 2047.1, 0.120, (-0.022, -0.016, 150.0), (-0.004, -0.009, 0.0)),
    MuscleSpec("deltoid_anterior", 1142.6, 0.098, None, (0.008, 0.020, 0.005), (0.015, -0.003, 0.0)),
    MuscleSpec("deltoid_posterior", 259.9, 0.137, None, (-0.004, -0.025, -0.010), (0.015, -0.006, 0.0)),
    MuscleSpec("pectoralis_major", 1270.3, 0.140, None, (-0.025, 0.012, 0.015), (-0.004, -0.015, 0.0)),
    MuscleSpec("infraspinatus", 1210.8, 0.076, None, (0.004, -0.003, -0.020), (0.0, 0.0, 0.004)),
    # unrecorded synergists ----------------------------------------------------------------
    MuscleSpec("brachialis", 987.3, 0.086, (0.009, 0.021, 100.0), (0.0, 0.0, 0.0)),
    MuscleSpec("brachioradialis", 261.3, 0.173, (0.025, 0.060, 105.0), (0.0, 0.0, 0.0)),
    MuscleSpec("deltoid_middle", 1142.6, 0.108, None, (0.025, 0.003, 0.0), (0.008, 0.0, 0.0)),
    MuscleSpec("supraspinatus", 487.8, 0.068, None, (0.022, 0.004, 0.0), (-0.004, 0.0, 0.0)),
    MuscleSpec("subscapularis", 1377.8, 0.087, None, (0.0, 0.003, 0.020), (0.0, 0.0, -0.004)),
    MuscleSpec("latissimus_dorsi", 1059.9, 0.255, None, (-0.028, -0.022, 0.010), (0.0, -0.010, 0.0)),
    MuscleSpec("teres_major", 425.4, 0.162, None, (-0.022, -0.025, 0.010), (0.0, -0.008, 0.0)),
    MuscleSpec("coracobrachialis", 242.5, 0.093, None, (-0.006, 0.015, 0.002), (0.0, 0.0, 0.0)),
    MuscleSpec("teres_minor", 354.3, 0.074, None, (-0.003, -0.005, -0.018), (0.0, 0.0, 0.003)),
)
LIGHT_MUSCLE_NAMES: tuple[str, ...] = tuple(m.name for m in MUSCLES)
assert LIGHT_MUSCLE_NAMES[: len(MUSCLE_NAMES)] == MUSCLE_NAMES

#: Nominal crosstalk: (electrode muscle, neighbour, fraction of the neighbour's signal seen).
#: Surface crosstalk on the upper arm is typically 5-15 % of the neighbour's amplitude
#: (De Luca & Merletti 1988; Farina et al. 2004); deep muscles contribute little.
CROSSTALK: tuple[tuple[str, str, float], ...] = (
    ("biceps", "brachialis", 0.15),
    ("biceps", "brachioradialis", 0.06),
    ("biceps", "triceps", 0.03),
    ("biceps", "deltoid_anterior", 0.03),
    ("triceps", "biceps", 0.03),
    ("triceps", "latissimus_dorsi", 0.04),
    ("triceps", "teres_major", 0.03),
    ("triceps", "deltoid_posterior", 0.04),
    ("deltoid_anterior", "pectoralis_major", 0.10),
    ("deltoid_anterior", "deltoid_middle", 0.12),
    ("deltoid_anterior", "biceps", 0.04),
    ("deltoid_anterior", "coracobrachialis", 0.04),
    ("deltoid_posterior", "deltoid_middle", 0.12),
    ("deltoid_posterior", "infraspinatus", 0.08),
    ("deltoid_posterior", "teres_major", 0.05),
    ("deltoid_posterior", "triceps", 0.03),
    ("pectoralis_major", "deltoid_anterior", 0.08),
    ("pectoralis_major", "coracobrachialis", 0.05),
    ("infraspinatus", "deltoid_posterior", 0.10),
    ("infraspinatus", "teres_major", 0.08),
    ("infraspinatus", "supraspinatus", 0.03),
    ("infraspinatus", "latissimus_dorsi", 0.03),
    ("infraspinatus", "teres_minor", 0.10),
    ("deltoid_posterior", "teres_minor", 0.04),
)

# Winter (2009), "Biomechanics and Motor Control of Human Movement", Table 4.1.
_UPPER_ARM_LEN_PER_H = 0.186
_FOREARM_LEN_PER_H = 0.146
_HAND_LEN_PER_H = 0.108
_UPPER_ARM_MASS_PER_BW = 0.028
_FOREARM_MASS_PER_BW = 0.016
_HAND_MASS_PER_BW = 0.006
_UPPER_ARM_COM = 0.436
_FOREARM_COM = 0.430
_HAND_COM = 0.506
#: Grip centre of a handle, fraction of hand length from the wrist.
_GRIP = 0.40
# Thelen (2003) Hill-type curves: Gaussian active force-length, exponential passive.
_FL_GAMMA = 0.45
_PE_K = 4.0
_PE_STRAIN0 = 0.6


def _m(values: object) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ArmParams:
    """Everything that makes one participant's light arm theirs.

    Build the nominal arm with ``ArmParams()`` or a random participant with
    :meth:`sample`. Arrays are read-only.

    Attributes
    ----------
    height_m, mass_kg : float
        Stature and body mass.
    upper_arm_m : float
        Shoulder centre to elbow centre, m.
    forearm_m : float
        Elbow centre to the grip centre of the handle, m.
    upper_arm_kg, forearm_hand_kg : float
        Segment masses, kg.
    upper_arm_com_m, forearm_com_m : float
        Centre-of-mass distance from the proximal joint, m.
    fmax_n : ndarray, shape (M,), N
        Maximum isometric force per muscle.
    fiber_m : ndarray, shape (M,), m
        Optimal fibre length per muscle.
    length_offset : ndarray, shape (M,)
        Normalised fibre length at ``Q_NEUTRAL`` minus 1 (where each muscle sits on its
        force-length curve in the neutral posture).
    elbow_arm : ndarray, shape (M, 3)
        ``(r_extended_m, r_peak_m, angle_peak_rad)`` per muscle (zeros when not crossing).
    shoulder_arm_m : ndarray, shape (3, M), m
        Shoulder moment arms at ``Q_NEUTRAL`` (rows: abduction, flexion, internal rotation).
    shoulder_slope_m : ndarray, shape (3, M), m/rad
        Change of each shoulder moment arm with its own coordinate.
    crosstalk : ndarray, shape (6, M)
        Electrode mixing matrix (1 on the recorded muscle).
    swivel_rad : float
        Elbow swivel angle the person adopts: rotation of the elbow about the shoulder-hand
        line away from its lowest position, positive outward (lateral), rad.
    shoulder_pos_m : ndarray, shape (3,), m
        Shoulder centre in the robot base frame.
    """

    height_m: float = 1.75
    mass_kg: float = 75.0
    upper_arm_m: float = _UPPER_ARM_LEN_PER_H * 1.75
    forearm_m: float = (_FOREARM_LEN_PER_H + _GRIP * _HAND_LEN_PER_H) * 1.75
    upper_arm_kg: float = _UPPER_ARM_MASS_PER_BW * 75.0
    forearm_hand_kg: float = (_FOREARM_MASS_PER_BW + _HAND_MASS_PER_BW) * 75.0
    upper_arm_com_m: float = _UPPER_ARM_COM * _UPPER_ARM_LEN_PER_H * 1.75
    forearm_com_m: float = 0.0  # filled from the other lengths when 0 (see __post_init__)
    fmax_n: np.ndarray = field(default_factory=lambda: _m([m.fmax_n for m in MUSCLES]))
    fiber_m: np.ndarray = field(default_factory=lambda: _m([m.fiber_m for m in MUSCLES]))
    length_offset: np.ndarray = field(default_factory=lambda: _m(np.zeros(len(MUSCLES))))
    elbow_arm: np.ndarray = field(
        default_factory=lambda: _m(
            [(m.elbow[0], m.elbow[1], m.elbow[2] * DEG) if m.elbow else (0.0, 0.0, 1.0) for m in MUSCLES]
        )
    )
    shoulder_arm_m: np.ndarray = field(default_factory=lambda: _m(np.array([m.shoulder for m in MUSCLES]).T))
    shoulder_slope_m: np.ndarray = field(
        default_factory=lambda: _m(np.array([m.shoulder_slope for m in MUSCLES]).T)
    )
    crosstalk: np.ndarray = field(default_factory=lambda: _nominal_crosstalk())
    swivel_rad: float = 25.0 * DEG
    shoulder_pos_m: np.ndarray = field(default_factory=lambda: _m(SHOULDER_IN_BASE_M))

    def __post_init__(self) -> None:
        n_m = len(MUSCLES)
        if self.forearm_com_m == 0.0:
            object.__setattr__(self, "forearm_com_m", _forearm_com(self.height_m, self.forearm_m))
        for name, value in (
            ("height_m", self.height_m),
            ("mass_kg", self.mass_kg),
            ("upper_arm_m", self.upper_arm_m),
            ("forearm_m", self.forearm_m),
            ("upper_arm_kg", self.upper_arm_kg),
            ("forearm_hand_kg", self.forearm_hand_kg),
        ):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"ArmParams.{name} must be a positive finite number, got {value}")
        for name, shape in (
            ("fmax_n", (n_m,)),
            ("fiber_m", (n_m,)),
            ("length_offset", (n_m,)),
            ("elbow_arm", (n_m, 3)),
            ("shoulder_arm_m", (3, n_m)),
            ("shoulder_slope_m", (3, n_m)),
            ("crosstalk", (len(MUSCLE_NAMES), n_m)),
            ("shoulder_pos_m", (3,)),
        ):
            arr = np.array(getattr(self, name), dtype=np.float64)
            if arr.shape != shape:
                raise ValueError(f"ArmParams.{name} must have shape {shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"ArmParams.{name} contains non-finite values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if np.any(self.fmax_n <= 0) or np.any(self.fiber_m <= 0):
            raise ValueError("ArmParams.fmax_n and ArmParams.fiber_m must be > 0")

    @classmethod
    def sample(cls, rng: np.random.Generator) -> ArmParams:
        """A random participant drawn from adult population ranges (see ``docs/participant.md``).

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of all randomness (the caller seeds it).
        """
        n_m = len(MUSCLES)
        height = float(np.clip(rng.normal(1.74, 0.08), 1.58, 1.95))
        bmi = float(np.clip(rng.normal(24.0, 3.0), 18.5, 32.0))
        mass = bmi * height**2
        upper_arm = _UPPER_ARM_LEN_PER_H * height * float(np.clip(rng.normal(1.0, 0.03), 0.93, 1.07))
        forearm = (_FOREARM_LEN_PER_H + _GRIP * _HAND_LEN_PER_H) * height * float(
            np.clip(rng.normal(1.0, 0.03), 0.93, 1.07)
        )
        # Strength: a global factor (the nominal model is a strong male; Holzbaur 2005 scaled to
        # match strong subjects) times a per-muscle factor.
        strength = float(np.clip(rng.lognormal(np.log(0.75), 0.22), 0.5, 1.25))
        fmax = np.array([m.fmax_n for m in MUSCLES]) * strength * np.clip(rng.lognormal(0.0, 0.15, n_m), 0.7, 1.4)
        fiber = np.array([m.fiber_m for m in MUSCLES]) * (height / 1.75) * rng.uniform(0.9, 1.1, n_m)
        length_offset = rng.uniform(-0.12, 0.12, n_m)
        size = height / 1.75
        arm_scale = size * np.clip(rng.lognormal(0.0, 0.10, n_m), 0.75, 1.3)
        nominal = cls()
        elbow_arm = nominal.elbow_arm.copy()
        elbow_arm[:, :2] *= arm_scale[:, None]
        elbow_arm[:, 2] += np.where(np.any(elbow_arm[:, :2] != 0, axis=1), rng.uniform(-10, 10, n_m) * DEG, 0.0)
        shoulder_arm = nominal.shoulder_arm_m * arm_scale[None, :]
        shoulder_slope = nominal.shoulder_slope_m * size * rng.uniform(0.6, 1.4, (3, n_m))
        crosstalk = np.eye(len(MUSCLE_NAMES), n_m)
        for rec, nb, frac in CROSSTALK:
            crosstalk[LIGHT_MUSCLE_NAMES.index(rec), LIGHT_MUSCLE_NAMES.index(nb)] = frac * rng.uniform(0.5, 1.6)
        return cls(
            height_m=height,
            mass_kg=mass,
            upper_arm_m=upper_arm,
            forearm_m=forearm,
            upper_arm_kg=_UPPER_ARM_MASS_PER_BW * mass,
            forearm_hand_kg=(_FOREARM_MASS_PER_BW + _HAND_MASS_PER_BW) * mass,
            upper_arm_com_m=_UPPER_ARM_COM * upper_arm,
            forearm_com_m=_forearm_com(height, forearm),
            fmax_n=fmax,
            fiber_m=fiber,
            length_offset=length_offset,
            elbow_arm=elbow_arm,
            shoulder_arm_m=shoulder_arm,
            shoulder_slope_m=shoulder_slope,
            crosstalk=crosstalk,
            swivel_rad=float(rng.uniform(15.0, 35.0) * DEG),
        )

    def summary(self) -> dict[str, float]:
        """JSON-friendly headline values (for recording metadata)."""
        return {
            "height_m": round(self.height_m, 4),
            "mass_kg": round(self.mass_kg, 2),
            "upper_arm_m": round(self.upper_arm_m, 4),
            "forearm_m": round(self.forearm_m, 4),
            "fmax_total_n": round(float(self.fmax_n.sum()), 1),
            "swivel_deg": round(self.swivel_rad / DEG, 2),
        }


def _forearm_com(height: float, forearm_m: float) -> float:
    """Forearm+hand centre of mass from the elbow, m (segment masses per Winter 2009)."""
    fa_len = forearm_m - _GRIP * _HAND_LEN_PER_H * height
    hand_len = _HAND_LEN_PER_H * height
    m_fa, m_h = _FOREARM_MASS_PER_BW, _HAND_MASS_PER_BW
    return (m_fa * _FOREARM_COM * fa_len + m_h * (fa_len + _HAND_COM * hand_len)) / (m_fa + m_h)


def _nominal_crosstalk() -> np.ndarray:
    x = np.eye(len(MUSCLE_NAMES), len(MUSCLES))
    for rec, nb, frac in CROSSTALK:
        x[LIGHT_MUSCLE_NAMES.index(rec), LIGHT_MUSCLE_NAMES.index(nb)] = frac
    x.setflags(write=False)
    return x


@kernel
def _kinematics(q: np.ndarray, lu: float, lf: float, kin: np.ndarray) -> None:  # pragma: no cover - numba
    """Thorax-frame kinematics of ``q`` (4,) rad into ``kin`` (6, 3): the elbow and grip
    positions relative to the shoulder (m), then the four joint axes (elbow, abduction,
    flexion, rotation; unit vectors)."""
    th, qx, qy, qz = q[0], q[1], q[2], q[3]
    ca, sa = math.cos(-qy), math.sin(-qy)
    cb, sb = math.cos(-qx), math.sin(-qx)
    cg, sg = math.cos(qz), math.sin(qz)
    # AB = Ry(-qy) @ Rx(-qx): columns
    ab00, ab01, ab02 = ca, 0.0, -sa
    ab10, ab11, ab12 = sa * sb, cb, ca * sb
    ab20, ab21, ab22 = sa * cb, -sb, ca * cb
    c00, c01, c02 = ab00 * cg + ab10 * sg, ab01 * cg + ab11 * sg, ab02 * cg + ab12 * sg
    c10, c11, c12 = -ab00 * sg + ab10 * cg, -ab01 * sg + ab11 * cg, -ab02 * sg + ab12 * cg
    ce, se = math.cos(th), math.sin(th)
    e0, e1, e2 = -lu * ab20, -lu * ab21, -lu * ab22
    kin[0, 0], kin[0, 1], kin[0, 2] = e0, e1, e2
    kin[1, 0] = e0 + lf * (se * c00 - ce * ab20)
    kin[1, 1] = e1 + lf * (se * c01 - ce * ab21)
    kin[1, 2] = e2 + lf * (se * c02 - ce * ab22)
    kin[2, 0], kin[2, 1], kin[2, 2] = -c10, -c11, -c12
    kin[3, 0], kin[3, 1], kin[3, 2] = -ca, 0.0, sa
    kin[4, 0], kin[4, 1], kin[4, 2] = 0.0, -1.0, 0.0
    kin[5, 0], kin[5, 1], kin[5, 2] = ab20, ab21, ab22


@kernel
def _point_jacobian(kin: np.ndarray, px: float, py: float, pz: float, distal: bool, out: np.ndarray) -> None:  # pragma: no cover - numba
    """Thorax-frame Jacobian rows (4, 3) into ``out`` of the point ``(px, py, pz)`` on the arm
    (row k: axis_k x (point - joint centre_k); the elbow row is zero for a proximal point)."""
    if distal:
        r0, r1, r2 = px - kin[0, 0], py - kin[0, 1], pz - kin[0, 2]
        out[0, 0] = kin[2, 1] * r2 - kin[2, 2] * r1
        out[0, 1] = kin[2, 2] * r0 - kin[2, 0] * r2
        out[0, 2] = kin[2, 0] * r1 - kin[2, 1] * r0
    else:
        out[0, 0], out[0, 1], out[0, 2] = 0.0, 0.0, 0.0
    for k in range(1, 4):
        a0, a1, a2 = kin[k + 2, 0], kin[k + 2, 1], kin[k + 2, 2]
        out[k, 0] = a1 * pz - a2 * py
        out[k, 1] = a2 * px - a0 * pz
        out[k, 2] = a0 * py - a1 * px


@kernel
def _gravity(kin: np.ndarray, ku: float, kf: float, mu_g: float, mf_g: float, out: np.ndarray) -> None:  # pragma: no cover - numba
    """Gravity torque (4,) N m into ``out``: upper-arm and forearm+hand weights (``mu_g``,
    ``mf_g``, N) at their centres of mass (fractions ``ku``, ``kf`` along the segments)."""
    e0, e1, e2 = kin[0, 0], kin[0, 1], kin[0, 2]
    j_u = np.empty((4, 3))
    j_f = np.empty((4, 3))
    _point_jacobian(kin, e0 * ku, e1 * ku, e2 * ku, False, j_u)
    _point_jacobian(kin, e0 + (kin[1, 0] - e0) * kf, e1 + (kin[1, 1] - e1) * kf, e2 + (kin[1, 2] - e2) * kf, True, j_f)
    # z of T equals z of the base frame: the vertical component of each column.
    for k in range(4):
        out[k] = mu_g * j_u[k, 2] + mf_g * j_f[k, 2]


@kernel
def _moment_arms(q: np.ndarray, pk: np.ndarray, drop: np.ndarray, th: np.ndarray, inv_th: np.ndarray, mask: np.ndarray,
                 sh_arm: np.ndarray, sh_slope: np.ndarray, q_neutral: np.ndarray, r: np.ndarray) -> None:  # pragma: no cover - numba
    """Moment arms R(q) (4, M) into ``r`` (see :meth:`LightArm.moment_arms`)."""
    for j in range(r.shape[1]):
        x = (q[0] - th[j]) * inv_th[j]
        r[0, j] = (pk[j] - drop[j] * (x * x)) * mask[j]
    for i in range(1, 4):
        dq = q[i] - q_neutral[i]
        for j in range(r.shape[1]):
            r[i, j] = sh_arm[i - 1, j] + sh_slope[i - 1, j] * dq


@kernel
def _posture_kernel(
    q: np.ndarray, lu: float, lf: float, flip: np.ndarray, length_offset: np.ndarray, dl_dq: np.ndarray,
    q_neutral: np.ndarray, fmax: np.ndarray, fmax_pe: np.ndarray, fl_k: float, pe_k: float,
    pk: np.ndarray, drop: np.ndarray, th: np.ndarray, inv_th: np.ndarray, mask: np.ndarray, sh_arm: np.ndarray,
    sh_slope: np.ndarray, grav: np.ndarray, jac: np.ndarray, r: np.ndarray, fa: np.ndarray, fp: np.ndarray, tg: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested through LightArm.posture_terms)
    """:meth:`LightArm.posture_terms` into ``jac`` (3, 4), ``r`` (4, M), ``fa``, ``fp`` (M,), ``tg`` (4,);
    ``grav`` = (ku, kf, upper-arm weight, forearm+hand weight). Same operations as the methods."""
    kin = np.empty((6, 3))
    _kinematics(q, lu, lf, kin)
    pj = np.empty((4, 3))
    _point_jacobian(kin, kin[1, 0], kin[1, 1], kin[1, 2], True, pj)
    jac[:, :] = np.dot(flip, pj.T)
    dq = q - q_neutral
    dl = length_offset + np.dot(dl_dq, dq)  # normalised fibre length - 1
    for j in range(fa.shape[0]):
        fa[j] = fmax[j] * math.exp(dl[j] * dl[j] * fl_k)
        fp[j] = fmax_pe[j] * math.expm1(max(dl[j], 0.0) * pe_k)
    _moment_arms(q, pk, drop, th, inv_th, mask, sh_arm, sh_slope, q_neutral, r)
    _gravity(kin, grav[0], grav[1], grav[2], grav[3], tg)


@kernel
def _ik_kernel(
    target: np.ndarray, q0: np.ndarray, has_q0: bool, shoulder: np.ndarray, lu: float, lf: float, d_min: float,
    d_max: float, swivel: float, q_lo: np.ndarray, q_hi: np.ndarray, q: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested through LightArm.inverse_kinematics)
    """:meth:`LightArm.inverse_kinematics` into ``q`` (4,) rad (same operations, same order)."""
    # base -> thorax (R_BASE_FROM_THORAX = diag(-1, -1, 1) is its own inverse)
    vx, vy, vz = shoulder[0] - target[0], shoulder[1] - target[1], target[2] - shoulder[2]
    d = math.sqrt(vx * vx + vy * vy + vz * vz)
    if d < 1e-9:
        vx, vy, vz, d = 1.0, 0.0, 0.0, 1.0
    nx, ny, nz = vx / d, vy / d, vz / d
    d = min(max(d, d_min), d_max)
    cos_e = (d * d - lu * lu - lf * lf) / (2 * lu * lf)
    elbow_angle = math.acos(min(max(cos_e, -1.0), 1.0))
    # Elbow on the circle about n: centre c*n, radius rad.
    c = (lu * lu - lf * lf + d * d) / (2 * d)
    rad = math.sqrt(max(lu * lu - c * c, 0.0))
    # lowest point of the circle: -z projected orthogonal to n
    dx, dy, dz = nx * nz, ny * nz, -1.0 + nz * nz
    nd = math.sqrt(dx * dx + dy * dy + dz * dz)
    if nd > 1e-6:
        dx, dy, dz = dx / nd, dy / nd, dz / nd
    else:
        dx, dy, dz = -1.0, 0.0, 0.0
    # outward (lateral) direction: down x n; points to the person's right for a forward reach
    lx, ly, lz = dy * nz - dz * ny, dz * nx - dx * nz, dx * ny - dy * nx
    cs, sn = math.cos(swivel), math.sin(swivel)
    ex = c * nx + rad * (cs * dx + sn * lx)
    ey = c * ny + rad * (cs * dy + sn * ly)
    ez = c * nz + rad * (cs * dz + sn * lz)
    # humerus frame: z_l from elbow to shoulder, x_l the forearm direction orthogonal to it
    zx, zy, zz = -ex / lu, -ey / lu, -ez / lu
    fx, fy, fz = nx * d - ex, ny * d - ey, nz * d - ez
    fz_dot = fx * zx + fy * zy + fz * zz
    xx, xy, xz = fx - fz_dot * zx, fy - fz_dot * zy, fz - fz_dot * zz
    xn = math.sqrt(xx * xx + xy * xy + xz * xz)
    if xn > 1e-9:
        xx, xy, xz = xx / xn, xy / xn, xz / xn
    else:  # straight arm: any x_l orthogonal to z_l; take y_T x z_l
        xx, xy, xz = zz, 0.0, -zx
        xn = math.sqrt(xx * xx + xz * xz)
        if xn == 0.0:
            xn = 1.0
        xx, xz = xx / xn, xz / xn
    yy_ = zz * xx - zx * xz  # y component of y_l = z_l x x_l (needed only for gamma)
    # R = Ry(a) Rx(b) Rz(g): R[:, 2] = (sa cb, -sb, ca cb), R[1, :2] = (cb sg, cb cg)
    beta = math.asin(min(max(-zy, -1.0), 1.0))
    alpha = math.atan2(zx, zz)
    gamma = math.atan2(xy, yy_)
    q[0], q[1], q[2], q[3] = elbow_angle, -beta, -alpha, gamma
    if has_q0:
        for i in range(1, 4):
            q[i] = q0[i] + (q[i] - q0[i] + np.pi) % (2 * np.pi) - np.pi
    for i in range(4):
        q[i] = min(max(q[i], q_lo[i]), q_hi[i])


def _check_q(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (4,):
        raise ValueError(f"joint angles q must have shape (4,) rad, got {q.shape}")
    return q


class LightArm:
    """The light 4-DoF arm of one participant; implements :class:`~.base.ArmModel`.

    Parameters
    ----------
    params : ArmParams
        Anthropometry, strength and moment arms (``ArmParams.sample(rng)`` for a random person).
    """

    muscle_names: tuple[str, ...] = LIGHT_MUSCLE_NAMES
    recorded_muscles: tuple[str, ...] = MUSCLE_NAMES

    def __init__(self, params: ArmParams) -> None:
        self.params = params
        self._ext = params.elbow_arm[:, 0]
        self._pk = params.elbow_arm[:, 1]
        self._th = params.elbow_arm[:, 2]
        self._crosses_elbow = np.any(params.elbow_arm[:, :2] != 0.0, axis=1)
        self._elbow_mask = self._crosses_elbow.astype(np.float64)
        self._inv_th = 1.0 / self._th
        self._drop = self._pk - self._ext
        self._sh_arm = np.asarray(params.shoulder_arm_m)
        self._sh_slope = np.asarray(params.shoulder_slope_m)
        # gravity: centre-of-mass fractions of the upper arm and forearm+hand, their weights (N)
        self._grav = np.array([
            params.upper_arm_com_m / params.upper_arm_m, params.forearm_com_m / params.forearm_m,
            params.upper_arm_kg * G_M_S2, params.forearm_hand_kg * G_M_S2,
        ])
        self._posture_fn = _posture_kernel.compiled()
        # Moment arms at the neutral posture (used for the fibre-length integral).
        self._r_neutral = self.moment_arms(Q_NEUTRAL)
        # d(normalised fibre length)/dq at the neutral posture, (M, 4)
        self._dl_dq = -self._r_neutral.T / params.fiber_m[:, None]
        self._fmax_pe = params.fmax_n / (np.exp(_PE_K) - 1.0)
        lu, lf = params.upper_arm_m, params.forearm_m
        #: reachable shell of shoulder-grip distances (elbow inside its limits), m
        self._d_max = (lu + lf) * 0.995
        self._d_min = max(abs(lu - lf), math.sqrt(lu**2 + lf**2 + 2 * lu * lf * math.cos(Q_LIMITS[0, 1]))) * 1.005

    # ----------------------------------------------------------------- ArmModel protocol
    def crosstalk(self) -> np.ndarray:
        """Mixing from muscle activity to electrodes, shape (6, M)."""
        return self.params.crosstalk

    def _kin(self, q: np.ndarray) -> np.ndarray:
        """:func:`_kinematics` of ``q`` (6, 3)."""
        kin = np.empty((6, 3))
        _kinematics.compiled()(_check_q(q), self.params.upper_arm_m, self.params.forearm_m, kin)
        return kin

    def hand_position(self, q: np.ndarray) -> np.ndarray:
        """Hand (grip centre) position, robot base frame, m; ``q`` (4,) rad -> (3,)."""
        hand = self._kin(q)[1]
        s = self.params.shoulder_pos_m
        # R_BASE_FROM_THORAX = diag(-1, -1, 1)
        return np.array([s[0] - hand[0], s[1] - hand[1], s[2] + hand[2]])

    def elbow_position(self, q: np.ndarray) -> np.ndarray:
        """Elbow centre, robot base frame, m; ``q`` (4,) rad -> (3,)."""
        elbow = self._kin(q)[0]
        s = self.params.shoulder_pos_m
        return np.array([s[0] - elbow[0], s[1] - elbow[1], s[2] + elbow[2]])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Hand Jacobian d(hand position)/dq in the robot base frame, shape (3, 4), m/rad.

        Column k is ``axis_k x (hand - joint_centre_k)`` (revolute joints in series).
        """
        kin = self._kin(q)
        pj = np.empty((4, 3))
        _point_jacobian.compiled()(kin, kin[1, 0], kin[1, 1], kin[1, 2], True, pj)
        return _FLIP @ pj.T

    def inverse_kinematics(self, hand_pos_m: np.ndarray, q0: np.ndarray | None = None) -> np.ndarray:
        """Joint angles (4,) rad putting the grip at ``hand_pos_m`` (3,) m, base frame.

        Closed form: the elbow angle follows from the shoulder-hand distance (clipped to the
        reachable shell), the elbow lies on the circle about the shoulder-hand line at the
        participant's swivel angle (``ArmParams.swivel_rad`` outward from its lowest point),
        and the shoulder Euler angles follow from the humerus frame. ``q0`` only picks the
        2*pi branch of the angles nearest to it. Results are clipped to ``Q_LIMITS``.
        """
        p = self.params
        target = np.asarray(hand_pos_m, dtype=np.float64)
        if target.shape != (3,) or not math.isfinite(float(target[0]) + float(target[1]) + float(target[2])):
            raise ValueError(f"hand_pos_m must be a finite (3,) position in m, got {target!r}")
        q = np.empty(4)
        _ik_kernel.compiled()(
            target, _Q_LO if q0 is None else _check_q(q0), q0 is not None, p.shoulder_pos_m, p.upper_arm_m,
            p.forearm_m, self._d_min, self._d_max, p.swivel_rad, _Q_LO, _Q_HI, q,
        )
        return q

    def moment_arms(self, q: np.ndarray) -> np.ndarray:
        """Moment-arm matrix R(q), shape (4, M), m; joint torque = R @ muscle force.

        Elbow row: a parabola through ``r_extended`` at 0 rad with its vertex ``r_peak`` at
        ``angle_peak`` (the shape of Murray et al. 1995). Shoulder rows: the neutral value
        plus ``shoulder_slope`` times the deviation of the row's own coordinate.
        """
        r = np.empty((4, len(MUSCLES)))
        _moment_arms.compiled()(
            _check_q(q), self._pk, self._drop, self._th, self._inv_th, self._elbow_mask, self._sh_arm,
            self._sh_slope, Q_NEUTRAL, r,
        )
        return r

    def normalized_fiber_length(self, q: np.ndarray) -> np.ndarray:
        """Fibre length over optimal fibre length, shape (M,) (rigid tendon).

        ``l(q) = l(q_n) - r(q_n)^T (q - q_n)`` to first order (a positive moment arm shortens
        the muscle when its coordinate grows).
        """
        q = _check_q(q)
        p = self.params
        return 1.0 + p.length_offset - (self._r_neutral.T @ (q - Q_NEUTRAL)) / p.fiber_m

    def max_active_force(self, q: np.ndarray) -> np.ndarray:
        """Active force at full activation, shape (M,), N (Gaussian force-length, Thelen 2003)."""
        lt = self.normalized_fiber_length(q)
        return self.params.fmax_n * np.exp(-((lt - 1.0) ** 2) / _FL_GAMMA)

    def passive_force(self, q: np.ndarray) -> np.ndarray:
        """Passive fibre force, shape (M,), N (exponential above optimal length, Thelen 2003)."""
        lt = self.normalized_fiber_length(q)
        stretch = np.maximum(lt - 1.0, 0.0)
        return self.params.fmax_n * (np.exp(_PE_K * stretch / _PE_STRAIN0) - 1.0) / (np.exp(_PE_K) - 1.0)

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """Torque the muscles must supply to hold the arm still, shape (4,), N m.

        ``sum_i J_ci(q)^T (0, 0, m_i g)`` over the upper arm and forearm+hand centres of mass.
        """
        g = self._grav
        tg = np.empty(4)
        _gravity.compiled()(self._kin(q), g[0], g[1], g[2], g[3], tg)
        return tg

    # ----------------------------------------------------------------- fast combined path
    def posture_terms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(J, R, F_active_max, F_passive, tau_gravity)`` at ``q`` in one compiled pass (same
        values as the individual methods; the participant core calls this once per sub-step)."""
        p = self.params
        n_m = len(MUSCLES)
        jac, r, fa, fp, tg = np.empty((3, 4)), np.empty((4, n_m)), np.empty(n_m), np.empty(n_m), np.empty(4)
        self._posture_fn(
            _check_q(q), p.upper_arm_m, p.forearm_m, _FLIP, p.length_offset, self._dl_dq, Q_NEUTRAL, p.fmax_n,
            self._fmax_pe, -1.0 / _FL_GAMMA, _PE_K / _PE_STRAIN0, self._pk, self._drop, self._th, self._inv_th,
            self._elbow_mask, self._sh_arm, self._sh_slope, self._grav, jac, r, fa, fp, tg,
        )
        return jac, r, fa, fp, tg


def make_light_arm(rng: np.random.Generator) -> LightArm:
    """Factory for the backend registry: a random participant's light arm."""
    return LightArm(ArmParams.sample(rng))
