"""High-fidelity arm backend: MyoSuite's myoArm (MoBL-ARMS) musculoskeletal model in MuJoCo.

The light participant runs on a 4-DoF hand-built arm. This backend takes the posture-dependent
biomechanics from the validated myoArm model shipped by the installed ``myo-sim`` package
(Apache-2.0; derived from the MoBL-ARMS upper-extremity model, Holzbaur et al. 2005):
moment arms, force-length gains and passive forces of the real shoulder and elbow muscles,
gravity and the hand's Jacobian, all queried from MuJoCo itself.

Model
-----
``myo_sim.load_spec("myoarm")`` composes the arm fragments (``models/arm/assets``) with the
passive anatomical torso scaffold, which carries the ``chest_r`` sites and wrapping geoms that
PECM2/3 and LAT1-3 run over. We add one site (the hand point) to that spec in memory and compile
it; no model file is copied into this repository.

Coordinates
-----------
myoArm has 38 joints. Four are independent and driven by the recording's angles; the shoulder
girdle (sternoclavicular, acromioclavicular, scapulothoracic and the humeral "phantom" joints)
follows ``shoulder_elv_r`` and ``shoulder1_r2_r`` follows ``elv_angle_r`` through the model's own
joint-equality constraints (polynomial couplings). Forearm rotation, wrist, thumb and fingers are
held at :data:`NEUTRAL_JOINTS` (0 rad unless listed).

The recording's angles ``q = (elbow, shoulder_x, shoulder_y, shoulder_z)`` (rad) mean what they
mean for the light model: elbow flexion and the intrinsic Y-X-Z Euler angles (abduction, flexion,
internal rotation) of the humerus relative to the thorax, ``R_sh = Ry(-flex) Rx(-abd) Rz(rot)``,
identity with the arm hanging. For myoArm ``R_sh`` is the orientation of ``humerus_r`` (girdle
motion included, as an upper-arm IMU sees it) relative to the model's zero pose. The model
coordinates ``qm = (elbow_flexion_r, elv_angle_r, shoulder_elv_r, shoulder_rot_r)`` follow from
``q`` by Newton's method (:meth:`_Evaluator.model_from_rec`), with the exact coordinate Jacobian
``T = d qm / d q`` from MuJoCo's rotational body Jacobian.

Generalised forces in model joint space are projected onto the recording's angles through the
coupling Jacobian ``C(qm) = d qpos / d qm`` (virtual work: the ideal equality constraints do no
work along the constraint manifold) and then through ``T``::

    R(q)   = - T^T C^T M_act^T          (4, M)  with M_act = MuJoCo's actuator_moment (nu, nv)
    g(q)   =   T^T C^T qfrc_bias        (4,)    at zero velocity (gravity only)
    J(q)   =   R_base J_site C T        (3, 4)

MuJoCo's muscle force is negative (pulling), so ``moment @ actuator_force`` is the joint torque;
with tension ``f = -actuator_force >= 0`` our convention ``tau = R @ f`` needs the minus sign
above. Active and passive force are separated with ``mj_fwdActuation`` at activation 1 and 0, at
zero muscle velocity: at the protocols' hand speeds (<= 0.02 m/s) muscles change length by a few
mm/s against a maximal shortening velocity of about 1 m/s, where MuJoCo's force-velocity factor
is within about 1 % of 1.

Frame of the force axes
-----------------------
Positions, Jacobian rows and hand forces are in the robot base frame used by all participants
(see :data:`MODEL_TO_BASE`): the person faces the robot's YZ-plane.
"""

from __future__ import annotations

import importlib
import math
import threading
import warnings
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from myocollab.config import MUSCLE_NAMES
from myocollab.sim.participant.base import R_BASE_FROM_THORAX, WORKSPACE_CENTER_M
from myocollab.sim.participant.sharing import produced_force

#: Shoulder and elbow muscles of myoArm that this backend uses (MuJoCo actuator names), M = 23.
#: Forearm, wrist and hand muscles are left out: their joints are held at the neutral pose.
MYOARM_MUSCLES: tuple[str, ...] = (
    "DELT1",
    "DELT2",
    "DELT3",
    "SUPSP",
    "INFSP",
    "SUBSC",
    "TMIN",
    "TMAJ",
    "PECM1",
    "PECM2",
    "PECM3",
    "LAT1",
    "LAT2",
    "LAT3",
    "CORB",
    "TRIlong",
    "TRIlat",
    "TRImed",
    "ANC",
    "BIClong",
    "BICshort",
    "BRA",
    "BRD",
)

#: Muscles under the six electrodes (emg1..emg6), in ``config.MUSCLE_NAMES`` order: biceps
#: (long head), triceps (long head), anterior deltoid, posterior deltoid, pectoralis major
#: (clavicular part), infraspinatus.
MYOARM_RECORDED: tuple[str, ...] = ("BIClong", "TRIlong", "DELT1", "DELT3", "PECM1", "INFSP")

#: Crosstalk from unrecorded neighbours into each electrode (fraction of the neighbour's
#: activation that appears at the electrode, before per-participant jitter). Chosen from the
#: anatomy (which muscles lie under or beside each standard SENIAM site); surface crosstalk
#: of 5-30 % between adjacent muscles is the range reported for the upper arm and shoulder.
CROSSTALK_NEIGHBOURS: Mapping[str, Mapping[str, float]] = {
    "BIClong": {"BICshort": 0.30, "BRA": 0.15, "DELT1": 0.03},
    "TRIlong": {"TRIlat": 0.25, "TRImed": 0.10, "TMAJ": 0.05, "DELT3": 0.05},
    "DELT1": {"DELT2": 0.20, "PECM1": 0.08, "BICshort": 0.03},
    "DELT3": {"DELT2": 0.20, "TMIN": 0.10, "INFSP": 0.05},
    "PECM1": {"PECM2": 0.30, "DELT1": 0.10, "PECM3": 0.05},
    "INFSP": {"TMIN": 0.25, "DELT3": 0.05, "TMAJ": 0.05, "SUPSP": 0.03},
    # the two electrodes of the "paper+bra+trilat" set (issue 12's observability test), chosen
    # from the anatomy the same way and fixed before any run: brachialis is recorded at the
    # distal lateral upper arm, beside and under the biceps and next to brachioradialis; the
    # lateral triceps head at the lateral posterior upper arm, beside the long head, over the
    # distal medial head
    "BRA": {"BIClong": 0.20, "BICshort": 0.15, "BRD": 0.15, "TRIlat": 0.03},
    "TRIlat": {"TRIlong": 0.25, "TRImed": 0.15, "ANC": 0.03, "DELT3": 0.03},
}

#: Electrode sets of a myoArm participant (name -> myoArm muscle under each electrode, channel
#: order). ``"paper"`` is the paper's six (:data:`MYOARM_RECORDED`, the default); the
#: ``"paper+bra+trilat"`` set adds brachialis and the lateral triceps head as emg7 and emg8, to
#: test whether six electrodes limit how well the hand force (x above all) is observed. The
#: first six channels of every set are the paper's, in ``config.MUSCLE_NAMES`` order.
ELECTRODE_SETS: Mapping[str, tuple[str, ...]] = {
    "paper": MYOARM_RECORDED,
    "paper+bra+trilat": (*MYOARM_RECORDED, "BRA", "TRIlat"),
}


def _electrode_set(name: str) -> tuple[str, ...]:
    """The myoArm muscles of electrode set ``name`` (:data:`ELECTRODE_SETS`); a clear error for another name."""
    if name not in ELECTRODE_SETS:
        raise ValueError(f"MyoArmParams.electrodes must be one of {sorted(ELECTRODE_SETS)}, got {name!r}")
    return ELECTRODE_SETS[name]


#: Channel names of the electrodes beyond the paper's six (model muscle -> recording channel name).
EXTRA_CHANNEL_NAMES: Mapping[str, str] = {"BRA": "brachialis", "TRIlat": "triceps_lateral"}

#: Arm backend names registered for each electrode set (``"myoarm"`` is the paper's six).
ARM_NAMES: Mapping[str, str] = {"paper": "myoarm", "paper+bra+trilat": "myoarm+bra+trilat"}

#: Independent model joints driven by the recording's four angles (order of ``q_model``).
MODEL_JOINTS: tuple[str, ...] = ("elbow_flexion_r", "elv_angle_r", "shoulder_elv_r", "shoulder_rot_r")

#: Joints of the neutral pose listed explicitly (all other non-driven joints are 0 rad): forearm
#: rotation at the model's zero and the fingers' MCP and PIP joints closed around a handle.
NEUTRAL_JOINTS: Mapping[str, float] = {
    "pro_sup_r": 0.0,
    "mcp2_flexion_r": 0.8,
    "mcp3_flexion_r": 0.8,
    "mcp4_flexion_r": 0.8,
    "mcp5_flexion_r": 0.8,
    "pm2_flexion_r": 0.8,
    "pm3_flexion_r": 0.8,
    "pm4_flexion": 0.8,
    "pm5_flexion_r": 0.8,
}

#: Rotation from the myoArm world frame (x to the person's left, y backwards, z up) to the shared
#: thorax frame of :mod:`~myocollab.sim.participant.base` (x forward, y left, z up).
R_THORAX_FROM_MODEL: np.ndarray = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
R_THORAX_FROM_MODEL.setflags(write=False)

#: p_base = MODEL_TO_BASE @ (p_model - shoulder_model) + shoulder_base, where the shoulder is
#: the glenohumeral centre (origin of ``humerus_r``) at q = 0 (see :attr:`MyoArm.shoulder_base_m`).
MODEL_TO_BASE: np.ndarray = np.asarray(R_BASE_FROM_THORAX) @ R_THORAX_FROM_MODEL
MODEL_TO_BASE.setflags(write=False)

#: Posture in model coordinates (elbow_flexion_r, elv_angle_r, shoulder_elv_r, shoulder_rot_r),
#: rad, at which inverse kinematics starts by default: elbow at 90 deg, humerus elevated 40 deg in
#: a plane 75 deg forward of the abduction plane, no axial rotation. The myoArm participant
#: stands so that this posture puts the hand at the shared ``WORKSPACE_CENTER_M`` (see
#: :attr:`MyoArm.shoulder_base_m`); :attr:`MyoArm.nominal_q` is it in recording angles.
NOMINAL_Q_MODEL: np.ndarray = np.array([1.57, 1.3, 0.7, 0.0])
NOMINAL_Q_MODEL.setflags(write=False)

#: Box (model coordinates, rad) that inverse kinematics keeps the posture in. Narrower than the
#: model's joint ranges: keeps the elevation away from the coordinate singularity at 0 (where
#: the plane of elevation is undefined) and avoids strong axial rotation, where DELT2 and
#: TRIlong passive forces reach hundreds of N and +-40 N at the hand is no longer producible.
COMFORT_BOX_MODEL: tuple[np.ndarray, np.ndarray] = (
    np.array([0.2, 0.0, 0.1, -0.6]),
    np.array([2.2, 2.2, 1.6, 0.6]),
)

#: The point of the hand that holds the handle: a site added on ``thirdmc_r`` halfway along the
#: third metacarpal, body frame, m.
HAND_SITE_NAME = "myocollab_hand"
_HAND_SITE_BODY = "thirdmc_r"

_MODEL_LOCK = threading.Lock()


# ---------------------------------------------------------------------------------------- model
@dataclass(frozen=True)
class _Compiled:
    """The compiled myoArm model with the index bookkeeping this backend needs."""

    model: Any  # mujoco.MjModel (typed loosely: mujoco ships no stubs)
    muscle_ids: np.ndarray  # (M,) actuator ids of MYOARM_MUSCLES
    indep_dofs: np.ndarray  # (4,) dof addresses of MODEL_JOINTS
    indep_qpos: np.ndarray  # (4,) qpos addresses of MODEL_JOINTS
    model_range: np.ndarray  # (4, 2) joint ranges of MODEL_JOINTS, rad
    qpos_neutral: np.ndarray  # (nq,) neutral pose of all joints
    # joint-equality couplings: (dependent qpos adr, dependent dof adr, independent index k, polycoef (5,))
    couplings: tuple[tuple[int, int, int, np.ndarray], ...]
    site_id: int
    humerus_body: int
    shoulder_model_m: np.ndarray  # (3,) humerus origin at q = 0, model frame
    myo_sim_version: str


def _silence_mujoco_warnings() -> Any:
    """Install a no-op MuJoCo warning handler (so myo_sim's compile writes no MUJOCO_LOG.TXT)."""
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda _msg: None)
    return previous


def _prune(spec: Any) -> None:
    """Delete the actuators outside :data:`MYOARM_MUSCLES` and every tendon none of the kept ones pulls.

    Forearm and hand muscles act on joints held at the neutral pose; their passive force has no
    moment on the four driven joints anywhere in :data:`COMFORT_BOX_MODEL` (0 N m at 300 random
    postures of the full model; only SUP is stretched, and it acts on forearm rotation alone),
    and the glenohumeral ligament tendons carry no stiffness. The tests check that every
    quantity of the kept muscles is identical with and without pruning. Pruning makes a posture
    evaluation about three times faster.
    """
    keep = set(MYOARM_MUSCLES)
    kept_tendons: set[str] = set()
    for act in list(spec.actuators):
        if act.name in keep:
            kept_tendons.add(act.target)
        else:
            spec.delete(act)
    for ten in list(spec.tendons):
        if ten.name not in kept_tendons:
            spec.delete(ten)


@lru_cache(maxsize=2)
def _compiled(prune: bool = True) -> _Compiled:
    """Load, extend and compile myoArm once per process (about 1 s).

    ``prune`` drops the muscles and tendons this backend does not use (see :func:`_prune`).
    """
    with _MODEL_LOCK:
        try:
            import mujoco
            import myo_sim
        except ImportError as exc:  # pragma: no cover - both are hard dependencies
            raise ImportError(
                "the myoarm participant backend needs the 'mujoco' and 'myo-sim' packages "
                "(pip install -c constraints.txt myo-sim)"
            ) from exc
        if not hasattr(myo_sim, "load_spec"):
            raise ImportError(
                f"installed myo-sim {getattr(myo_sim, '__version__', '?')} has no load_spec(); "
                "the myoarm backend needs myo-sim >= 0.2 (composed models)"
            )
        previous = _silence_mujoco_warnings()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                spec = myo_sim.load_spec("myoarm")
                body = spec.body(_HAND_SITE_BODY)
                if body is None:
                    raise RuntimeError(f"myoArm has no body {_HAND_SITE_BODY!r} (myo-sim changed?)")
                child = spec.body("3proxph_r")
                half = 0.5 * np.asarray(child.pos, dtype=float) if child is not None else np.zeros(3)
                body.add_site(name=HAND_SITE_NAME, pos=half.tolist(), size=[0.005, 0.005, 0.005])
                if prune:
                    _prune(spec)
                model = spec.compile()
        finally:
            mujoco.set_mju_user_warning(previous)

        def jid(name: str) -> int:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise RuntimeError(f"myoArm has no joint {name!r} (myo-sim changed?)")
            return int(i)

        def aid(name: str) -> int:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if i < 0:
                raise RuntimeError(f"myoArm has no muscle actuator {name!r} (myo-sim changed?)")
            return int(i)

        indep = [jid(n) for n in MODEL_JOINTS]
        couplings: list[tuple[int, int, int, np.ndarray]] = []
        for e in range(model.neq):
            if model.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or not model.eq_active0[e]:
                continue
            j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
            if j2 not in indep:
                raise RuntimeError(
                    f"myoArm equality {e} couples joint {j1} to {j2}, which is not one of {MODEL_JOINTS}"
                )
            if model.qpos0[model.jnt_qposadr[j1]] != 0.0 or model.qpos0[model.jnt_qposadr[j2]] != 0.0:
                # MuJoCo's joint equality is polynomial in offsets from qpos0; all zero in myoArm
                raise RuntimeError(f"myoArm equality {e} has joints with non-zero reference positions")
            couplings.append(
                (
                    int(model.jnt_qposadr[j1]),
                    int(model.jnt_dofadr[j1]),
                    indep.index(j2),
                    np.array(model.eq_data[e, :5], dtype=float),
                )
            )
        qpos_neutral = np.zeros(model.nq)
        for name, value in NEUTRAL_JOINTS.items():
            qpos_neutral[model.jnt_qposadr[jid(name)]] = value
        humerus = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "humerus_r")
        data = mujoco.MjData(model)
        data.qpos[:] = qpos_neutral
        mujoco.mj_kinematics(model, data)
        return _Compiled(
            model=model,
            muscle_ids=np.array([aid(n) for n in MYOARM_MUSCLES], dtype=int),
            indep_dofs=np.array([model.jnt_dofadr[j] for j in indep], dtype=int),
            indep_qpos=np.array([model.jnt_qposadr[j] for j in indep], dtype=int),
            model_range=np.array([model.jnt_range[j] for j in indep], dtype=float),
            qpos_neutral=qpos_neutral,
            couplings=tuple(couplings),
            site_id=int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, HAND_SITE_NAME)),
            humerus_body=int(humerus),
            shoulder_model_m=np.array(data.xpos[humerus], dtype=float),
            myo_sim_version=str(getattr(myo_sim, "__version__", "unknown")),
        )


@dataclass(frozen=True)
class PostureQuantities:
    """Everything the participant needs at one posture, in recording coordinates (before strength scaling).

    Attributes
    ----------
    hand_m : ndarray, shape (3,), m
        Hand point in the robot base frame.
    jacobian : ndarray, shape (3, 4), m/rad
    moment_arms : ndarray, shape (4, M), m
    max_active_n : ndarray, shape (M,), N
        Isometric force at activation 1 minus the passive force (force-length scaled).
    passive_n : ndarray, shape (M,), N
    gravity_nm : ndarray, shape (4,), N m
    """

    hand_m: np.ndarray
    jacobian: np.ndarray
    moment_arms: np.ndarray
    max_active_n: np.ndarray
    passive_n: np.ndarray
    gravity_nm: np.ndarray


def _rot_x(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def shoulder_euler(r_sh: np.ndarray) -> np.ndarray:
    """Recording shoulder angles (abduction, flexion, internal rotation), rad, of a humerus orientation.

    Inverts ``R_sh = Ry(-flexion) @ Rx(-abduction) @ Rz(rotation)`` (the light model's intrinsic
    Y-X-Z convention, thorax frame, identity with the arm hanging).
    """
    a = math.asin(min(1.0, max(-1.0, float(r_sh[1, 2]))))
    b = math.atan2(-float(r_sh[0, 2]), float(r_sh[2, 2]))
    c = math.atan2(float(r_sh[1, 0]), float(r_sh[1, 1]))
    return np.array([a, b, c])


def euler_rate_matrix(e: np.ndarray) -> np.ndarray:
    """E with angular velocity (thorax frame) ``omega = E @ d(abduction, flexion, rotation)/dt``, (3, 3).

    Columns: ``Ry(-b) @ (-e_x)``, ``-e_y`` and ``Ry(-b) @ Rx(-a) @ e_z`` for ``e = (a, b, c)``.
    """
    ca, sa = math.cos(e[0]), math.sin(e[0])
    cb, sb = math.cos(e[1]), math.sin(e[1])
    # Ry(-b) = [[cb, 0, -sb], [0, 1, 0], [sb, 0, cb]];  Rx(-a) e_z = (0, sa, ca)
    return np.array([[-cb, 0.0, -sb * ca], [0.0, -1.0, sa], [-sb, 0.0, cb * ca]])


def _inv3(m: np.ndarray) -> tuple[np.ndarray, float]:
    """Inverse of a 3x3 matrix by cofactors and its scaled determinant (|det| / prod of column norms)."""
    (a, b, c), (d, e, f), (g, h, i) = m.tolist()
    A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
    det = a * A + b * B + c * C
    norms = math.sqrt((a * a + d * d + g * g) * (b * b + e * e + h * h) * (c * c + f * f + i * i))
    scaled = abs(det) / norms if norms > 0 else 0.0
    if det == 0.0:
        return np.full((3, 3), np.inf), 0.0
    inv = np.array(
        [
            [A, -(b * i - c * h), b * f - c * e],
            [B, a * i - c * g, -(a * f - c * d)],
            [C, -(a * h - b * g), a * e - b * d],
        ]
    )
    return inv / det, scaled


def _wrap(x: np.ndarray) -> np.ndarray:
    return (x + np.pi) % (2.0 * np.pi) - np.pi


class _Evaluator:
    """Queries MuJoCo at one posture (owns an MjData; not thread-safe).

    ``qm`` are model coordinates (elbow_flexion_r, elv_angle_r, shoulder_elv_r, shoulder_rot_r);
    ``q`` are the recording's angles (elbow, abduction, flexion, internal rotation).
    """

    def __init__(self, prune: bool = True) -> None:
        import mujoco

        self._mj = mujoco
        self.c = _compiled(prune)
        m = self.c.model
        self.data = mujoco.MjData(m)
        self._moment = np.zeros((m.nu, m.nv))
        self._bias = np.zeros(m.nv)
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self.n_evaluations = 0
        self._shoulder_base = np.zeros(3)
        cp = self.c.couplings
        self._dep_qadr = np.array([t[0] for t in cp], dtype=int)
        self._dep_dadr = np.array([t[1] for t in cp], dtype=int)
        self._dep_k = np.array([t[2] for t in cp], dtype=int)
        self._dep_poly = np.array([t[3] for t in cp], dtype=float).reshape(len(cp), 5)
        self._C0 = np.zeros((m.nv, 4))
        self._C0[self.c.indep_dofs, np.arange(4)] = 1.0
        self.data.qpos[:] = self.c.qpos_neutral
        self.data.qvel[:] = 0.0
        self.kin_model(np.zeros(4))
        self._hum0 = np.array(self.data.xmat[self.c.humerus_body], dtype=float).reshape(3, 3)
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._known: OrderedDict[bytes, np.ndarray] = OrderedDict()
        # stand so that NOMINAL_Q_MODEL puts the hand at the shared workspace centre
        self.kin_model(NOMINAL_Q_MODEL)
        self._shoulder_base = np.asarray(WORKSPACE_CENTER_M, dtype=float) - self.hand()

    # ----------------------------------------------------------------- model coordinates
    def _dependent(self, qm: np.ndarray) -> np.ndarray:
        x = qm[self._dep_k]
        pc = self._dep_poly
        return pc[:, 0] + x * (pc[:, 1] + x * (pc[:, 2] + x * (pc[:, 3] + x * pc[:, 4])))

    def coupling(self, qm: np.ndarray) -> np.ndarray:
        """C = d qpos / d qm (nv, 4) at model coordinates ``qm`` (from the equality polynomials)."""
        x = qm[self._dep_k]
        pc = self._dep_poly
        C = self._C0.copy()
        C[self._dep_dadr, self._dep_k] = pc[:, 1] + x * (2.0 * pc[:, 2] + x * (3.0 * pc[:, 3] + x * 4.0 * pc[:, 4]))
        return C

    def pose(self, qm: np.ndarray) -> None:
        """Write qpos for model coordinates ``qm`` and run ``mj_kinematics`` (no comPos)."""
        qpos = self.data.qpos
        qpos[self.c.indep_qpos] = qm
        qpos[self._dep_qadr] = self._dependent(qm)
        self._mj.mj_kinematics(self.c.model, self.data)

    def kin_model(self, qm: np.ndarray) -> np.ndarray:
        """Forward kinematics (and ``mj_comPos``) at model coordinates; returns C (nv, 4)."""
        qm = np.asarray(qm, dtype=float)
        self.pose(qm)
        self._mj.mj_comPos(self.c.model, self.data)
        return self.coupling(qm)

    def humerus_rotation(self) -> np.ndarray:
        """R_sh (3, 3): humerus orientation in the thorax frame relative to the hanging arm."""
        x = np.asarray(self.data.xmat[self.c.humerus_body]).reshape(3, 3)
        return R_THORAX_FROM_MODEL @ x @ self._hum0.T @ R_THORAX_FROM_MODEL.T

    def euler_jacobian(self, C: np.ndarray, e: np.ndarray) -> np.ndarray:
        """d(abduction, flexion, rotation) / d(elv_angle, shoulder_elv, shoulder_rot), (3, 3)."""
        self._mj.mj_jacBody(self.c.model, self.data, None, self._jacr, self.c.humerus_body)
        omega = R_THORAX_FROM_MODEL @ self._jacr @ C[:, 1:]
        return _inv3(euler_rate_matrix(e))[0] @ omega

    def rec_from_model(self, qm: np.ndarray, posed: bool = False) -> np.ndarray:
        """Recording angles (4,) of model coordinates ``qm`` (4,) (forward map).

        The pair is remembered, so that later queries at exactly these angles skip the Newton
        solve of :meth:`model_from_rec`.
        """
        qm = np.array(qm, dtype=float)
        if not posed:
            self.pose(qm)
        q = np.concatenate([[qm[0]], shoulder_euler(self.humerus_rotation())])
        self._known[q.tobytes()] = qm
        if len(self._known) > 256:
            self._known.popitem(last=False)
        return q

    def pose_rec(self, q: np.ndarray) -> np.ndarray:
        """Pose MjData (kinematics only) at recording angles ``q``; returns model coordinates."""
        qm = self._known.get(q.tobytes())
        if qm is None:
            qm, _ = self.model_from_rec(q)
        else:
            self.pose(qm)
        return qm

    def model_from_rec(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model coordinates for recording angles ``q`` by Newton's method.

        Returns ``(qm, T)`` with ``T = d qm / d q`` (4, 4); MjData is left posed at ``qm``
        (kinematics done) and the returned C of that posture is cached in ``self.C``.
        """
        target = q[1:]
        D: np.ndarray | None = None
        known = self._known.get(q.tobytes())
        if known is not None:
            qm = known.copy()
        elif self._last is not None and np.max(np.abs(_wrap(q - self._last[0]))) < 0.3:
            # first-order prediction from the previous solution: dq_model = T dq
            q_prev, qm_prev, D, T_prev = self._last
            qm = qm_prev + T_prev @ _wrap(q - q_prev)
        else:
            # spherical angles of the humerus axis as the first guess
            rot = _rot_y(-q[2]) @ _rot_x(-q[1])
            down = -rot[:, 2]
            se0 = float(np.arccos(np.clip(-down[2], -1.0, 1.0)))
            ea0 = float(np.arctan2(down[0], -down[1]))
            qm = np.array([q[0], ea0, max(se0, 0.05), q[3]])
        qm[0] = q[0]
        qm, e, D, converged = self._newton(qm, target, D)
        if not converged:
            # cold restarts over the plane of elevation (the map is strongly nonlinear near the
            # hanging arm, where the plane of elevation barely changes the humerus orientation)
            se0 = float(np.clip(qm[2], 0.05, 1.5))
            for ea0 in (-1.5, -0.75, 0.0, 0.75, 1.5, 2.2):
                start = np.array([q[0], ea0, se0, q[3]])
                qm, e, D, converged = self._newton(start, target, None)
                if converged:
                    break
        if not converged:
            raise ValueError(
                f"recording angles {np.round(q, 4).tolist()} rad have no myoArm posture "
                f"(shoulder orientation unreachable by elv_angle/shoulder_elv/shoulder_rot)"
            )
        rng_m = self.c.model_range
        if np.any(qm < rng_m[:, 0] - 1e-6) or np.any(qm > rng_m[:, 1] + 1e-6):
            raise ValueError(
                f"recording angles {np.round(q, 4).tolist()} rad need myoArm joint angles "
                f"{np.round(qm, 4).tolist()} rad outside the model's ranges {np.round(rng_m, 3).tolist()}"
            )
        self._mj.mj_comPos(self.c.model, self.data)
        C = self.coupling(qm)
        D = self.euler_jacobian(C, e)
        Dinv, scaled = _inv3(D)
        if not scaled > 1e-4:
            raise ValueError(
                f"recording angles {np.round(q, 4).tolist()} rad put myoArm's shoulder at its coordinate "
                f"singularity (humerus elevation {np.degrees(qm[2]):.1f} deg; the plane of elevation is "
                "undefined with the arm hanging)"
            )
        T = np.zeros((4, 4))
        T[0, 0] = 1.0
        T[1:, 1:] = Dinv
        self._last = (q.copy(), qm.copy(), D, T)
        self.C = C
        return qm, T

    def _newton(
        self, qm: np.ndarray, target: np.ndarray, D: np.ndarray | None, max_iter: int = 40
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, bool]:
        """Chord Newton on the shoulder Euler angles; reuses D while it converges fast.

        Returns ``(qm, e, D, converged)`` with MjData posed (kinematics only) at ``qm``.
        """
        qm = qm.copy()
        prev = np.inf
        e = np.zeros(3)
        for _ in range(max_iter):
            self.pose(qm)
            e = shoulder_euler(self.humerus_rotation())
            r = e - target
            if np.any(np.abs(r) > np.pi):
                r = _wrap(r)
            err = float(np.max(np.abs(r)))
            if err < 1e-9:
                return qm, e, D, True
            if D is None or err > 0.1 * prev:
                self._mj.mj_comPos(self.c.model, self.data)
                D = self.euler_jacobian(self.coupling(qm), e)
            prev = err
            Dinv, scaled = _inv3(D)
            step = Dinv @ r if scaled > 1e-12 else np.linalg.lstsq(D, r, rcond=None)[0]
            n = float(np.max(np.abs(step)))
            if n > 0.3:
                step *= 0.3 / n
            qm[1:] -= step
        return qm, e, D, False

    # ----------------------------------------------------------------- queries
    def hand(self) -> np.ndarray:
        p = np.array(self.data.site_xpos[self.c.site_id], dtype=float)
        return MODEL_TO_BASE @ (p - self.c.shoulder_model_m) + self._shoulder_base

    def jac(self, CT: np.ndarray) -> np.ndarray:
        self._mj.mj_jacSite(self.c.model, self.data, self._jacp, None, self.c.site_id)
        return MODEL_TO_BASE @ self._jacp @ CT

    def kinematics(self, q: np.ndarray) -> np.ndarray:
        """Pose MjData at recording angles ``q``; returns C @ T = d qpos / d q, (nv, 4)."""
        _, T = self.model_from_rec(np.asarray(q, dtype=float))
        return self.C @ T

    def evaluate(self, q: np.ndarray) -> PostureQuantities:
        mj, m, d, c = self._mj, self.c.model, self.data, self.c
        CT = self.kinematics(q)
        mj.mj_tendon(m, d)
        mj.mj_transmission(m, d)
        d.actuator_velocity[:] = 0.0
        d.act[:] = 1.0
        mj.mj_fwdActuation(m, d)
        f_full = -np.array(d.actuator_force[c.muscle_ids], dtype=float)
        d.act[:] = 0.0
        mj.mj_fwdActuation(m, d)
        f_pass = -np.array(d.actuator_force[c.muscle_ids], dtype=float)
        mj.mju_sparse2dense(self._moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        mj.mj_comVel(m, d)
        mj.mj_rne(m, d, 0, self._bias)
        self.n_evaluations += 1
        moment = -(CT.T @ self._moment[c.muscle_ids].T)
        return PostureQuantities(
            hand_m=self.hand(),
            jacobian=self.jac(CT),
            moment_arms=moment,
            max_active_n=np.maximum(f_full - f_pass, 0.0),
            passive_n=np.maximum(f_pass, 0.0),
            gravity_nm=CT.T @ self._bias,
        )


# ----------------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class MyoArmParams:
    """Per-participant variation of the myoArm backend.

    Attributes
    ----------
    strength : tuple of float, length M
        Per-muscle scale of the maximal isometric force F0 (scales active and passive force,
        both of which are proportional to F0 in MuJoCo's muscle model), dimensionless.
    crosstalk_scale : tuple of float, one per electrode (6 for the paper's set)
        Per-electrode scale of the neighbour crosstalk of :data:`CROSSTALK_NEIGHBOURS`.
    cache_size : int
        Number of distinct postures whose MuJoCo quantities are kept (LRU).
    posture_resolution_rad : float
        Postures are rounded to this grid before MuJoCo is queried (0 = exact). Rounding to
        1e-3 rad (0.06 deg) lets the 1 kHz samples of a slow guiding motion share evaluations.
    electrodes : str
        Key of :data:`ELECTRODE_SETS`: ``"paper"`` (the paper's six, default) or
        ``"paper+bra+trilat"`` (eight).
    """

    strength: tuple[float, ...] = field(default_factory=lambda: (1.0,) * len(MYOARM_MUSCLES))
    crosstalk_scale: tuple[float, ...] = (1.0,) * 6
    cache_size: int = 4096
    posture_resolution_rad: float = 0.0
    electrodes: str = "paper"

    def __post_init__(self) -> None:
        if len(self.strength) != len(MYOARM_MUSCLES):
            raise ValueError(
                f"MyoArmParams.strength needs {len(MYOARM_MUSCLES)} values (one per muscle), got {len(self.strength)}"
            )
        if not all(np.isfinite(s) and s > 0 for s in self.strength):
            raise ValueError(f"MyoArmParams.strength must be finite and > 0, got {self.strength}")
        n_el = len(_electrode_set(self.electrodes))
        if len(self.crosstalk_scale) != n_el:
            raise ValueError(
                f"MyoArmParams.crosstalk_scale needs {n_el} values (one per electrode of the "
                f"{self.electrodes!r} set), got {len(self.crosstalk_scale)}"
            )
        if not all(np.isfinite(s) and s >= 0 for s in self.crosstalk_scale):
            raise ValueError(f"MyoArmParams.crosstalk_scale must be finite and >= 0, got {self.crosstalk_scale}")
        if self.cache_size < 1:
            raise ValueError(f"MyoArmParams.cache_size must be >= 1, got {self.cache_size}")
        if not (np.isfinite(self.posture_resolution_rad) and self.posture_resolution_rad >= 0):
            raise ValueError(
                f"MyoArmParams.posture_resolution_rad must be >= 0, got {self.posture_resolution_rad}"
            )

    @classmethod
    def sample(
        cls,
        rng: np.random.Generator,
        *,
        strength_sd: float = 0.15,
        global_strength_sd: float = 0.15,
        crosstalk_sd: float = 0.3,
        **kwargs: Any,
    ) -> MyoArmParams:
        """Draw one participant.

        Strength: a global log-normal factor (sd ``global_strength_sd`` of log) times a
        per-muscle log-normal factor (sd ``strength_sd``), both with median 1; crosstalk scales
        log-normal with sd ``crosstalk_sd``, one per electrode of ``kwargs["electrodes"]``
        (default ``"paper"``). The draws come in that order, so a participant drawn with more
        electrodes has the same strengths and the same first six crosstalk scales.
        """
        n_el = len(_electrode_set(str(kwargs.get("electrodes", "paper"))))
        g = float(np.exp(rng.normal(0.0, global_strength_sd)))
        per = np.exp(rng.normal(0.0, strength_sd, size=len(MYOARM_MUSCLES)))
        xt = np.exp(rng.normal(0.0, crosstalk_sd, size=n_el))
        return cls(
            strength=tuple(float(v) for v in g * per),
            crosstalk_scale=tuple(float(v) for v in xt),
            **kwargs,
        )


# ------------------------------------------------------------------------------------- the arm
class MyoArm:
    """The myoArm backend of :class:`~myocollab.sim.participant.base.ArmModel`.

    Parameters
    ----------
    rng_or_params : numpy Generator, MyoArmParams or None
        A generator draws a participant with :meth:`MyoArmParams.sample`; params are used as
        given; None gives the unscaled model (strength 1, nominal crosstalk).

    Notes
    -----
    All queries take the recording's angles ``q`` (4,) rad. Each distinct posture costs one
    evaluation (the angle map by Newton's method, then MuJoCo kinematics, tendons, transmission,
    two ``mj_fwdActuation``, ``mj_rne`` and the Jacobians; about 0.5 ms CPU, see
    ``benchmarks/bench_myoarm.py``); results are kept in an LRU cache so the five quantities of
    one posture (:meth:`posture_terms`) cost one evaluation.
    """

    muscle_names: tuple[str, ...] = MYOARM_MUSCLES
    #: Electrode names in channel order: ``config.MUSCLE_NAMES`` (as every backend reports them),
    #: then :data:`EXTRA_CHANNEL_NAMES` of the further electrodes of ``params.electrodes``.
    recorded_muscles: tuple[str, ...] = MUSCLE_NAMES
    #: The myoArm muscle under each electrode (same order): ``ELECTRODE_SETS[params.electrodes]``
    #: (:data:`MYOARM_RECORDED` for the paper's six).
    recorded_model_muscles: tuple[str, ...] = MYOARM_RECORDED

    def __init__(self, rng_or_params: np.random.Generator | MyoArmParams | None = None) -> None:
        if isinstance(rng_or_params, np.random.Generator):
            params = MyoArmParams.sample(rng_or_params)
        elif rng_or_params is None:
            params = MyoArmParams()
        elif isinstance(rng_or_params, MyoArmParams):
            params = rng_or_params
        else:
            raise TypeError(
                f"MyoArm takes a numpy Generator, MyoArmParams or None, got {type(rng_or_params).__name__}"
            )
        self.params = params
        self.recorded_model_muscles = ELECTRODE_SETS[params.electrodes]
        self.recorded_muscles = (*MUSCLE_NAMES, *(EXTRA_CHANNEL_NAMES[m] for m in self.recorded_model_muscles[len(MUSCLE_NAMES) :]))
        self._ev = _Evaluator()
        self._strength = np.asarray(params.strength, dtype=float)
        self._cache: OrderedDict[bytes, PostureQuantities] = OrderedDict()
        rng_m = self._ev.c.model_range
        self._box_lo = np.maximum(COMFORT_BOX_MODEL[0], rng_m[:, 0])
        self._box_hi = np.minimum(COMFORT_BOX_MODEL[1], rng_m[:, 1])
        self.nominal_q: np.ndarray = self.from_model_coordinates(NOMINAL_Q_MODEL)
        """:data:`NOMINAL_Q_MODEL` in recording angles (4,) rad; its hand point is ``WORKSPACE_CENTER_M``."""

    # -------------------------------------------------------------------- bookkeeping
    @property
    def myo_sim_version(self) -> str:
        """Version of the installed myo-sim package whose model is used."""
        return self._ev.c.myo_sim_version

    @property
    def shoulder_base_m(self) -> np.ndarray:
        """Glenohumeral centre (at q = 0) in the robot base frame, (3,) m.

        The backend places the participant so that :data:`NOMINAL_Q_MODEL` puts the hand at the
        shared ``WORKSPACE_CENTER_M``: myoArm's segments (humerus 0.29 m, forearm and hand to
        the grip 0.30 m) differ from the light model's, and holding the workspace with the
        upper arm hanging close to the trunk would put DELT2 into its large-passive-force region.
        """
        return self._ev._shoulder_base.copy()

    @property
    def n_evaluations(self) -> int:
        """Number of MuJoCo posture evaluations so far (cache misses)."""
        return self._ev.n_evaluations

    def from_model_coordinates(self, qm: np.ndarray) -> np.ndarray:
        """Recording angles (4,) rad of myoArm model coordinates ``qm`` (4,) rad.

        ``qm = (elbow_flexion_r, elv_angle_r, shoulder_elv_r, shoulder_rot_r)``; the shoulder
        angles are the Y-X-Z Euler angles of the humerus (with the girdle it drags along)
        relative to the thorax, as in the light model.
        """
        qm = np.asarray(qm, dtype=float)
        if qm.shape != (4,) or not np.all(np.isfinite(qm)):
            raise ValueError(f"qm must be a finite (4,) vector of model coordinates in rad, got {qm!r}")
        return self._ev.rec_from_model(qm)

    def to_model_coordinates(self, q: np.ndarray) -> np.ndarray:
        """myoArm model coordinates (4,) rad for recording angles ``q`` (4,) rad (Newton solve)."""
        q = self._check_q(q)
        known = self._ev._known.get(q.tobytes())
        if known is not None:
            return known.copy()
        return self._ev.model_from_rec(q)[0].copy()

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (4,):
            raise ValueError(f"q must have shape (4,) (elbow, shoulder_x, shoulder_y, shoulder_z) rad, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"q must be finite, got {q}")
        return q

    def quantities(self, q: np.ndarray) -> PostureQuantities:
        """All MuJoCo quantities at ``q`` (cached; forces not yet strength-scaled)."""
        q = self._check_q(q)
        res = self.params.posture_resolution_rad
        if res > 0:
            q = np.round(q / res) * res
        key = q.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        out = self._ev.evaluate(q)
        self._cache[key] = out
        if len(self._cache) > self.params.cache_size:
            self._cache.popitem(last=False)
        return out

    def mujoco_state(self, q: np.ndarray) -> tuple[Any, Any]:
        """The (MjModel, MjData) posed at ``q`` after kinematics, tendons and transmission.

        For inspection (plots, checks against MuJoCo); the data object is this arm's working
        copy and is overwritten by the next query.
        """
        q = self._check_q(q)
        self._ev.kinematics(q)
        self._ev._mj.mj_tendon(self._ev.c.model, self._ev.data)
        self._ev._mj.mj_transmission(self._ev.c.model, self._ev.data)
        return self._ev.c.model, self._ev.data

    def muscle_lengths(self, q: np.ndarray) -> np.ndarray:
        """Musculotendon lengths (M,) m at ``q`` (MuJoCo ``actuator_length``)."""
        _, d = self.mujoco_state(q)
        return np.array(d.actuator_length[self._ev.c.muscle_ids], dtype=float)

    # -------------------------------------------------------------------- ArmModel protocol
    def crosstalk(self) -> np.ndarray:
        """Mixing from muscle activations to the electrodes, shape (C, M) (C = 6 for the paper's set), dimensionless."""
        X = np.zeros((len(self.recorded_model_muscles), len(MYOARM_MUSCLES)))
        idx = {n: i for i, n in enumerate(MYOARM_MUSCLES)}
        for c, name in enumerate(self.recorded_model_muscles):
            X[c, idx[name]] = 1.0
            for nb, w in CROSSTALK_NEIGHBOURS[name].items():
                X[c, idx[nb]] = w * self.params.crosstalk_scale[c]
        return X

    def hand_position(self, q: np.ndarray) -> np.ndarray:
        """Hand point (3,) m in the robot base frame for angles ``q`` (4,) rad."""
        q = self._check_q(q)
        hit = self._cache.get(q.tobytes())
        if hit is not None:
            return hit.hand_m.copy()
        self._ev.pose_rec(q)
        return self._ev.hand()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """d(hand position)/dq, shape (3, 4), m/rad (MuJoCo ``mj_jacSite`` through the coupling)."""
        return self.quantities(q).jacobian.copy()

    def moment_arms(self, q: np.ndarray) -> np.ndarray:
        """R(q), shape (4, M), m: torque on the recording's angles = R @ muscle tension."""
        return self.quantities(q).moment_arms.copy()

    def max_active_force(self, q: np.ndarray) -> np.ndarray:
        """Active isometric force at activation 1 (force-length scaled), shape (M,), N."""
        return self.quantities(q).max_active_n * self._strength

    def passive_force(self, q: np.ndarray) -> np.ndarray:
        """Passive force at activation 0, shape (M,), N."""
        return self.quantities(q).passive_n * self._strength

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """Torque the muscles must supply against gravity (MuJoCo ``qfrc_bias`` at rest), (4,) N m."""
        return self.quantities(q).gravity_nm.copy()

    def hand_force(self, q: np.ndarray, activation: np.ndarray) -> np.ndarray:
        """Hand force (3,) N produced by ``activation`` (M,) at ``q`` (Eq. 3, least-squares J^-T).

        ``F = pinv(J^T) (R (a * F_max + F_pass) - g)``: the force on the environment that the
        joint torques left over after gravity balance produce through the hand's Jacobian
        (computed by the participant core's :func:`~myocollab.sim.participant.sharing.produced_force`).
        """
        a = np.asarray(activation, dtype=float)
        if a.shape != (len(MYOARM_MUSCLES),):
            raise ValueError(f"activation must have shape ({len(MYOARM_MUSCLES)},), got {a.shape}")
        jac, r, fa, fp, g = self.posture_terms(q)
        return np.asarray(produced_force(jac, r, a * fa + fp, g))

    def inverse_kinematics(
        self,
        hand_pos_m: np.ndarray,
        q0: np.ndarray | None = None,
        *,
        tol_m: float = 1e-6,
        max_iter: int = 100,
        strict: bool = False,
    ) -> np.ndarray:
        """Angles (4,) rad that put the hand at ``hand_pos_m`` (3,) m, nearest to ``q0``.

        Damped least squares on the position error (in model coordinates) with the redundant
        DoF pulled towards ``q0`` (default :data:`NOMINAL_Q_MODEL`) in the null space, inside
        :data:`COMFORT_BOX_MODEL`. A target outside the reachable set gives the posture that
        comes closest (check with :meth:`hand_position`), as the participant core expects.

        Raises
        ------
        ValueError
            For a non-finite target; with ``strict=True`` also when the target is missed by
            more than 1 mm.
        """
        target = np.asarray(hand_pos_m, dtype=float)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ValueError(f"hand_pos_m must be a finite (3,) position in m, got {target!r}")
        ev = self._ev
        ref = NOMINAL_Q_MODEL.copy() if q0 is None else self.to_model_coordinates(q0)
        lo, hi = self._box_lo, self._box_hi
        qm = np.clip(ref, lo, hi)
        eye4 = np.eye(4)
        err = np.full(3, np.inf)
        best = (np.inf, qm.copy())
        for _ in range(max_iter):
            ev.pose(qm)
            err = target - ev.hand()
            e_norm = float(np.linalg.norm(err))
            if e_norm < best[0]:
                best = (e_norm, qm.copy())
            if e_norm < tol_m:
                break
            ev._mj.mj_comPos(ev.c.model, ev.data)
            Jq = ev.jac(ev.coupling(qm))
            JJt_inv, _ = _inv3(Jq @ Jq.T + 1e-8 * np.eye(3))
            Jp = Jq.T @ JJt_inv
            step = Jp @ err + 0.3 * (eye4 - Jp @ Jq) @ (ref - qm)
            n = float(np.linalg.norm(step))
            if n > 0.2:
                step *= 0.2 / n
            q_new = np.clip(qm + step, lo, hi)
            if np.max(np.abs(q_new - qm)) < 1e-12:
                break  # stuck on the box: the nearest reachable posture
            qm = q_new
        e_best, q_best = best
        posed = bool(np.array_equal(q_best, qm))  # MjData is still at the last pose
        qm = q_best
        if strict and e_best > 1e-3:
            raise ValueError(
                f"myoArm cannot reach hand position {np.round(target, 4).tolist()} m inside its comfortable "
                f"posture box (residual {e_best * 1000:.1f} mm)"
            )
        return ev.rec_from_model(qm, posed=posed)

    def posture_terms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(J, R, F_active_max, F_passive, tau_gravity)`` at ``q`` from one (cached) MuJoCo evaluation.

        Same values as the individual methods; the participant core calls this once per sub-step.
        """
        pq = self.quantities(q)
        return (
            pq.jacobian.copy(),
            pq.moment_arms.copy(),
            pq.max_active_n * self._strength,
            pq.passive_n * self._strength,
            pq.gravity_nm.copy(),
        )


def make_myoarm(rng: np.random.Generator | None = None) -> MyoArm:
    """Factory used by the participant registry: one myoArm participant drawn from ``rng``."""
    return MyoArm(rng)


def make_myoarm_bra_trilat(rng: np.random.Generator | None = None) -> MyoArm:
    """Factory of ``"myoarm+bra+trilat"``: the participant of :func:`make_myoarm` with eight electrodes.

    Same draws in the same order (same strengths, same first six crosstalk scales), then two
    more crosstalk scales for brachialis and the lateral triceps (``ELECTRODE_SETS``).
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    return MyoArm(MyoArmParams.sample(rng, electrodes="paper+bra+trilat"))


def _register() -> None:
    try:
        backends = importlib.import_module("myocollab.sim.participant.backends")
    except ImportError:  # registry not there yet: MyoArm is still usable directly
        return
    register = getattr(backends, "register_arm", None)
    if register is not None:
        register(ARM_NAMES["paper"], make_myoarm)
        register(ARM_NAMES["paper+bra+trilat"], make_myoarm_bra_trilat)


_register()

__all__: Sequence[str] = (
    "MYOARM_MUSCLES",
    "MYOARM_RECORDED",
    "CROSSTALK_NEIGHBOURS",
    "ELECTRODE_SETS",
    "EXTRA_CHANNEL_NAMES",
    "MODEL_JOINTS",
    "MyoArm",
    "MyoArmParams",
    "PostureQuantities",
    "make_myoarm",
    "make_myoarm_bra_trilat",
)
