"""The streaming core of the simulated participant: one call per chunk of samples.

Each :meth:`ParticipantStream.step` takes where the hand is (the robot handle) and the force
the person means to exert on it, and returns what the sensors saw during the chunk:

1. posture: ``q = IK(hand position)`` (nearest branch to the last posture);
2. muscle sharing: static optimisation with co-contraction (``sharing.MuscleSharing``) for
   ``J(q)^T F + tau_g(q)``; signal-dependent motor noise on the resulting excitation;
3. activation dynamics (``neuromuscular.activation_response``), then an electromechanical
   delay, then the hand force actually produced, by Eq. 3 (``sharing.produced_force``);
4. surface EMG from the excitation (``neuromuscular.EmgSynth``), so EMG leads force;
5. goniometer, IMU and force-sensor readings with noise, bias and drift.

Both the closed loop (assembly environment, LSL simulator) and the recorded sessions
(``Participant.simulate_session``) run through this class; there is no second copy.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from myocollab.sim.participant.base import ArmModel
from myocollab.sim.participant.config import NeuromuscularParams, ParticipantConfig
from myocollab.sim.participant.neuromuscular import EmgSynth, NoiseBank, synth_chunk_kernel
from myocollab.sim.participant.sharing import MuscleSharing
from myocollab.sim.participant.sharing import _f64 as _c64  # C-contiguous float64 (no copy when already)

#: Correlation time of the signal-dependent motor noise on the excitation, s.
MOTOR_NOISE_TAU_S: float = 0.05
#: Correlation time and relative spread of the slow drift of the co-contraction level.
COCONTRACTION_TAU_S: float = 3.0
COCONTRACTION_SPREAD: float = 0.3


class StreamChunk(NamedTuple):
    """What one :meth:`ParticipantStream.step` produced.

    Attributes
    ----------
    emg : ndarray, shape (n, C), mV
        Raw EMG of the arm's electrodes (channel order ``arm.recorded_muscles``: the six of
        ``config.MUSCLE_NAMES``, then any further ones, e.g. ``"myoarm+bra+trilat"``'s two).
    angles_deg : ndarray, shape (n, 4), deg
        Goniometer (elbow) and IMU (shoulder_x, shoulder_y, shoulder_z) readings.
    force_measured_n : ndarray, shape (n, 3), N
        Force-sensor reading of the hand force, robot base frame.
    force_produced_n : ndarray, shape (3,), N
        Noise-free hand force at the last sample (what acts on the robot handle).
    force_true_n : ndarray, shape (n, 3), N
        Noise-free hand force per sample.
    activation : ndarray, shape (n, M)
        Muscle activations driving force (before the electromechanical delay).
    excitation : ndarray, shape (n, M)
        Neural excitations (what the EMG amplitude follows).
    q_rad : ndarray, shape (4,), rad
        True joint angles at the end of the chunk.
    hand_pos_m : ndarray, shape (3,), m
        Hand position the arm actually reached (equals the request when ``in_reach``).
    effort : float
        Demanded torque over the capacity of the most loaded joint (> 1: infeasible demand).
    in_reach : bool
        The requested hand position was reachable within the joint limits.
    """

    emg: np.ndarray
    angles_deg: np.ndarray
    force_measured_n: np.ndarray
    force_produced_n: np.ndarray
    force_true_n: np.ndarray
    activation: np.ndarray
    excitation: np.ndarray
    q_rad: np.ndarray
    hand_pos_m: np.ndarray
    effort: float
    in_reach: bool


class ParticipantStream:
    """A participant in one session, stepped chunk by chunk (state carried across calls).

    Built by :meth:`myocollab.sim.participant.Participant.stream`; not usually constructed
    directly.

    Parameters
    ----------
    arm : ArmModel
        The participant's arm backend.
    traits : NeuromuscularParams
        The participant's neural, electrode and sensor properties.
    config : ParticipantConfig
    fs_hz : float
        Sample rate of all outputs, Hz.
    session_seed_seq : numpy.random.SeedSequence
        Root of all randomness of this session.
    """

    def __init__(
        self,
        arm: ArmModel,
        traits: NeuromuscularParams,
        config: ParticipantConfig,
        fs_hz: float,
        session_seed_seq: np.random.SeedSequence,
    ) -> None:
        if not (np.isfinite(fs_hz) and fs_hz >= 200.0):
            raise ValueError(f"fs_hz must be a finite rate >= 200 Hz (EMG needs bandwidth), got {fs_hz}")
        self.arm = arm
        self.traits = traits
        self.config = config
        self.fs_hz = float(fs_hz)
        self.dt_s = 1.0 / self.fs_hz
        self.ramp_n = max(int(round(self.fs_hz / config.share_rate_hz)), 1)
        self.n_muscles = len(arm.muscle_names)
        self.n_channels = len(arm.recorded_muscles)
        if traits.a_min.shape != (self.n_muscles,):
            raise ValueError(
                f"traits have {traits.a_min.shape[0]} muscles but the arm has {self.n_muscles}"
            )
        self._seq = session_seed_seq
        self._posture_terms = getattr(arm, "posture_terms", None)
        self._terms_key = b""
        self._terms_cache: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] = ()  # type: ignore[assignment]
        self._ik_key = b""
        self._ik_cache: tuple[np.ndarray, np.ndarray, bool] = ()  # type: ignore[assignment]
        self._sharing = MuscleSharing(self.n_muscles, traits.a_min)
        self._emd_n = int(round(traits.emd_s * self.fs_hz))
        self._emg_shape = np.ascontiguousarray(traits.emg_shape, dtype=np.float64)
        self._expm1_a = np.expm1(self._emg_shape)
        self._posture_gain = np.ascontiguousarray(traits.electrode_posture_gain, dtype=np.float64)
        self._chunk_fn = synth_chunk_kernel.compiled()
        self._pinv_jt = np.empty((3, 0), order="F")  # sized by the first _share (the arm's joint count)
        # Session-level properties: electrode placement, hum, sensor biases.
        rng = np.random.default_rng(self._child(0))
        gains = traits.electrode_gain_mv * np.clip(rng.lognormal(0.0, 0.15, self.n_channels), 0.6, 1.6)
        self.mixing = np.asarray(arm.crosstalk(), dtype=np.float64) * gains[:, None]
        self._hum_mv = traits.hum_mv * rng.uniform(0.5, 2.0, self.n_channels)
        self._hum_phase = rng.uniform(0.0, 2 * np.pi, (2, self.n_channels))
        self.angle_bias_deg = np.concatenate([rng.normal(0.0, 1.5, 1), rng.normal(0.0, 2.0, 3)])
        self.force_bias_n = rng.normal(0.0, 0.2, 3)
        self._trial = 0
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, hand_pos_m: np.ndarray | None = None, trial: int | None = None) -> None:
        """Start a new trial with the hand at rest at ``hand_pos_m`` (default: workspace centre).

        The k-th reset of a stream starts trial k; its noise is fixed by (participant seed,
        session seed, k), so a rerun with the same inputs repeats it exactly. ``trial`` sets k
        explicitly (>= 0), so a caller with its own seeding (the Gymnasium environment's
        ``reset(seed=...)``) gets reproducible trials within one session.
        """
        if trial is not None:
            if int(trial) < 0:
                raise ValueError(f"ParticipantStream.reset: trial must be >= 0, got {trial}")
            self._trial = int(trial)
        r_emg, r_sensor, r_motor = (np.random.default_rng(self._child(1, self._trial, k)) for k in range(3))
        self._trial += 1
        t = self.traits
        sensor_sd = np.array(
            [t.goniometer_noise_deg] + [t.imu_noise_deg] * 3 + [t.imu_drift_deg_sqrt_s * np.sqrt(self.dt_s)] * 3
            + [t.force_noise_n] * 3
        )
        # columns: goniometer + IMU white noise (4), IMU drift as a random walk (3), force noise (3)
        self._sensor_noise = NoiseBank(r_sensor, 10, sensor_sd, walk=(4, 7))
        self._rng_motor = r_motor
        self._emg = EmgSynth(
            self.fs_hz,
            self.traits.band_hz,
            self.mixing,
            self.traits.electrode_noise_mv,
            self._hum_mv,
            self._hum_phase,
            self.config.mains_hz,
            r_emg,
        )
        self._sharing.reset()
        self._motor = np.zeros(self.n_muscles)
        self._cc_state = 0.0
        pos = np.asarray(self.config.workspace_center_m if hand_pos_m is None else hand_pos_m, dtype=np.float64)
        self._check_vec(pos, "hand_pos_m")
        self._q = self.arm.inverse_kinematics(pos)
        self._q_ref = self._q.copy()
        a, _ = self._share(self._q, np.zeros(3), self.traits.cocontraction)
        self._u = a.copy()
        self._a = a.copy()
        self._delay = np.tile(a, (self._emd_n, 1))
        self.samples_done = 0

    def _child(self, *key: int) -> np.random.SeedSequence:
        """A SeedSequence derived from the session's by a fixed key (independent of call order)."""
        return np.random.SeedSequence(entropy=self._seq.entropy, spawn_key=(*self._seq.spawn_key, *key))

    @staticmethod
    def _check_vec(v: np.ndarray, name: str) -> None:
        # inf - inf and nan propagate into the sum, so one scalar check covers all three
        if v.shape != (3,) or not math.isfinite(float(v[0]) + float(v[1]) + float(v[2])):
            raise ValueError(f"{name} must be a finite array of shape (3,), got {v!r}")

    def _terms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        key = q.tobytes()
        if key == self._terms_key:  # the hand did not move: same posture, same terms
            return self._terms_cache
        if self._posture_terms is not None:
            terms = self._posture_terms(q)
        else:
            arm = self.arm
            terms = arm.jacobian(q), arm.moment_arms(q), arm.max_active_force(q), arm.passive_force(q), arm.gravity_torque(q)
        self._terms_key, self._terms_cache = key, terms
        return terms  # type: ignore[no-any-return]

    def _posture(self, pos: np.ndarray, q_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """``(q, reached position, in_reach)`` for a hand position (cached for a still hand)."""
        key = pos.tobytes() + q_prev.tobytes()
        if key == self._ik_key:
            return self._ik_cache
        q = self.arm.inverse_kinematics(pos, q_prev)
        reached = self.arm.hand_position(q)
        dx, dy, dz = (reached - pos).tolist()
        out = (q, reached, max(abs(dx), abs(dy), abs(dz)) < 1e-3)
        self._ik_key, self._ik_cache = key, out
        return out

    def _share(self, q: np.ndarray, force: np.ndarray, cc: float) -> tuple[np.ndarray, float]:
        jac, r, fa, fp, tg = self._terms(q)
        self._last_terms = (jac, r, fa, fp, tg)
        if self._pinv_jt.shape != (3, jac.shape[1]):  # J^{-T} (sharing.force_map), written by the same call
            self._pinv_jt = np.empty((3, jac.shape[1]), order="F")
        return self._sharing.solve(jac, r, fa, fp, tg, force, cc, self._pinv_jt)

    # ------------------------------------------------------------------ stepping
    def step(self, hand_pos_m: np.ndarray, hand_force_n: np.ndarray, n_samples: int) -> StreamChunk:
        """Advance by ``n_samples`` with the hand at ``hand_pos_m`` intending ``hand_force_n``.

        Parameters
        ----------
        hand_pos_m : ndarray, shape (3,), m
            Hand (handle) position at the end of the chunk, robot base frame. Positions out of
            reach are projected onto the reachable set (``in_reach`` is then False).
        hand_force_n : ndarray, shape (3,), N
            Force the person means to exert on the handle, robot base frame.
        n_samples : int
            Samples to produce (>= 1), e.g. 50 for a 50 ms control cycle at 1 kHz.

        Returns
        -------
        StreamChunk
        """
        pos = np.asarray(hand_pos_m, dtype=np.float64)
        force = np.asarray(hand_force_n, dtype=np.float64)
        self._check_vec(pos, "hand_pos_m")
        self._check_vec(force, "hand_force_n")
        n = int(n_samples)
        if n < 1 or n != n_samples:
            raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
        traits = self.traits
        chunk_s = n * self.dt_s
        q_prev = self._q
        q, reached, in_reach = self._posture(pos, q_prev)
        # Slowly drifting co-contraction and fast signal-dependent motor noise (OU processes).
        draw = self._rng_motor.standard_normal(self.n_muscles + 1)
        rho_cc = math.exp(-chunk_s / COCONTRACTION_TAU_S)
        self._cc_state = rho_cc * self._cc_state + math.sqrt(1 - rho_cc * rho_cc) * float(draw[-1])
        cc = traits.cocontraction * min(max(1.0 + COCONTRACTION_SPREAD * self._cc_state, 0.3), 2.0)
        a_target, effort = self._share(q, force, cc)
        jac, r, fa, fp, tg = self._last_terms
        nm, nc = self.n_muscles, self.n_channels
        u, a = np.empty((n, nm)), np.empty((n, nm))
        f_true, f_meas = np.empty((n, 3)), np.empty((n, 3))
        emg, angles = np.empty((n, nc)), np.empty((n, 4))
        self._chunk_fn(
            a_target, draw, self._motor, math.exp(-chunk_s / MOTOR_NOISE_TAU_S), traits.motor_noise_cv,
            self._u, self._a, traits.tau_act_s, traits.tau_deact_s, n, self.ramp_n, self.dt_s, self._delay,
            self._pinv_jt, _c64(r), _c64(fa), _c64(fp), _c64(tg), self._posture_gain, q, q_prev, self._q_ref,
            self._emg_shape, self._expm1_a, self._emg.take_noise(n), self._emg.mixing_t, self._sensor_noise.take(n),
            self.angle_bias_deg, self.force_bias_n, u, a, f_true, emg, angles, f_meas,
        )
        self._q = q
        self.samples_done += n
        return StreamChunk(emg, angles, f_meas, f_true[-1].copy(), f_true, a, u, q.copy(), reached.copy(), effort, in_reach)
