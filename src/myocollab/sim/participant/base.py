"""The arm-model protocol that every participant backend implements.

A backend (the light 4-DoF model in ``sim.participant.light_arm``, the myo-sim myoArm model in
``sim.participant.myoarm``) supplies posture-dependent biomechanics; the generic participant
code (muscle sharing, activation dynamics, EMG synthesis, protocols) is written once against
this protocol. Joint coordinates ``q`` are always the recording's four angles in radians, in
the order of ``config.ANGLE_NAMES``: (elbow flexion, shoulder_x, shoulder_y, shoulder_z).
Forces and positions are in the robot base frame (x, y, z), the person facing its YZ-plane.
Joint torque from muscle forces: ``tau = R(q) @ f`` (so the paper's R^T of Eq. 3 is our R).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class ArmModel(Protocol):
    """Posture-dependent arm biomechanics for one participant (parameters fixed at construction).

    Optional, for speed: a backend may also define ``posture_terms(q) -> (J, R, F_active_max,
    F_passive, tau_gravity)`` returning exactly what the five methods below return at ``q``;
    ``ParticipantStream`` calls it once per sub-step instead of the five separate methods.
    It is not part of the protocol, so backends without it still satisfy ``ArmModel``.
    """

    #: Names of all force-producing muscles, length M.
    muscle_names: tuple[str, ...]
    #: Names of the muscles under the six electrodes, in EMG channel order (emg1..emg6).
    recorded_muscles: tuple[str, ...]

    def crosstalk(self) -> np.ndarray:
        """Mixing from muscle activations to electrodes, shape (C, M), dimensionless.

        Row c gives how much each muscle's activity appears at electrode c (1 on the
        recorded muscle, small values for its neighbours).
        """
        ...

    def hand_position(self, q: np.ndarray) -> np.ndarray:
        """Hand position for joint angles ``q`` (4,) rad -> (3,) m, robot base frame."""
        ...

    def inverse_kinematics(self, hand_pos_m: np.ndarray, q0: np.ndarray | None = None) -> np.ndarray:
        """Joint angles (4,) rad that put the hand at ``hand_pos_m`` (3,) m (nearest to ``q0``)."""
        ...

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Hand Jacobian d(hand position)/dq, shape (3, 4), m/rad."""
        ...

    def moment_arms(self, q: np.ndarray) -> np.ndarray:
        """Moment-arm matrix R(q), shape (4, M), m: joint torque = R @ muscle force."""
        ...

    def max_active_force(self, q: np.ndarray) -> np.ndarray:
        """Active force at full activation (force-length scaled), shape (M,), N."""
        ...

    def passive_force(self, q: np.ndarray) -> np.ndarray:
        """Passive muscle force at rest activation, shape (M,), N."""
        ...

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """Joint torque the muscles must supply to hold the arm against gravity, shape (4,), N m."""
        ...


# ---------------------------------------------------------------------------- shared frame
#: Where the participant's right shoulder (glenohumeral centre) sits in the robot base frame, m.
#: The person stands in front of the robot facing it (looking along -x of the base frame, i.e.
#: facing the base frame's YZ-plane). Every backend uses this frame so that hand positions mean
#: the same thing whichever arm model produced them.
SHOULDER_IN_BASE_M: tuple[float, float, float] = (0.85, 0.05, 0.50)

#: Rotation from the participant's thorax frame (x forward, y to the person's left, z up) to the
#: robot base frame: the person faces -x, so forward = -x_base and left = -y_base (180 deg about z).
R_BASE_FROM_THORAX: np.ndarray = np.diag([-1.0, -1.0, 1.0])
R_BASE_FROM_THORAX.setflags(write=False)

#: Hand position that every simulated participant reaches comfortably, robot base frame, m:
#: 35 cm in front of the shoulder, 5 cm towards the midline and 20 cm below it.
WORKSPACE_CENTER_M: tuple[float, float, float] = (
    SHOULDER_IN_BASE_M[0] - 0.35,
    SHOULDER_IN_BASE_M[1] - 0.05,
    SHOULDER_IN_BASE_M[2] - 0.20,
)

#: Half side lengths of the box around :data:`WORKSPACE_CENTER_M` that every sampled
#: participant can reach with physiological joint angles (checked by the tests), m.
WORKSPACE_HALF_EXTENT_M: tuple[float, float, float] = (0.10, 0.12, 0.10)
