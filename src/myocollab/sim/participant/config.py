"""Configuration of the simulated participant: the protocol (fixed) and the person (sampled).

:class:`ParticipantConfig` holds what an experimenter sets (protocol, robot admittance,
workspace, sub-rate); :class:`NeuromuscularParams` holds what differs between people apart
from their arm mechanics (activation dynamics, co-contraction, electrodes, sensors) and is
drawn per participant seed. The arm mechanics live with the arm backend
(``light_arm.ArmParams``). Ranges are documented in ``docs/participant.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from myocollab.config import V_MAX_M_S
from myocollab.sim.participant.base import WORKSPACE_CENTER_M, WORKSPACE_HALF_EXTENT_M


@dataclass(frozen=True)
class ParticipantConfig:
    """Protocol and set-up of a simulated recording session (section 2.1.1).

    Attributes
    ----------
    share_rate_hz : float
        Rate of the muscle-sharing solve; excitations are ramped between solves, Hz. The EMG
        rate must be a whole multiple of it.
    force_max_n : float
        Largest intended hand-force magnitude of a push, N (paper: up to about 40 N).
    force_min_n : float
        Smallest intended magnitude of a (non-rest) push, N.
    rest_probability : float
        Probability that the next segment is a near-rest one (|F| < 2 N), in [0, 1).
    ramp_s : tuple[float, float]
        Range of the minimum-jerk transition time between intended forces, s.
    hold_s : tuple[float, float]
        Range of the time an intended force is held, s.
    wobble_fraction : float
        Standard deviation of the slow (0.4 s) wander of the held force, as a fraction of
        its magnitude (plus 0.3 N).
    admittance_damping_n_s_m : float
        Robot admittance during free guiding: v = F / D, N s/m (then clamped to v_max).
    v_max_m_s : float
        Per-axis robot velocity limit, m/s.
    workspace_center_m : tuple of 3 float
        Start and centre of the guided region, robot base frame, m.
    workspace_half_extent_m : tuple of 3 float
        Half side lengths of the guided box (virtual walls of the robot), m.
    mains_hz : float
        Mains frequency of the hum picked up by the electrodes, Hz (50 or 60).
    """

    share_rate_hz: float = 100.0
    force_max_n: float = 40.0
    force_min_n: float = 2.0
    rest_probability: float = 0.15
    ramp_s: tuple[float, float] = (0.3, 1.2)
    hold_s: tuple[float, float] = (0.4, 2.5)
    wobble_fraction: float = 0.06
    admittance_damping_n_s_m: float = 1500.0
    v_max_m_s: float = V_MAX_M_S
    workspace_center_m: tuple[float, float, float] = WORKSPACE_CENTER_M
    workspace_half_extent_m: tuple[float, float, float] = WORKSPACE_HALF_EXTENT_M
    mains_hz: float = 50.0

    def __post_init__(self) -> None:
        if not self.share_rate_hz > 0:
            raise ValueError(f"ParticipantConfig.share_rate_hz must be > 0, got {self.share_rate_hz}")
        if not 0 < self.force_min_n < self.force_max_n:
            raise ValueError(
                "ParticipantConfig.force_min_n and force_max_n must satisfy 0 < min < max, "
                f"got {self.force_min_n}, {self.force_max_n}"
            )
        if not 0 <= self.rest_probability < 1:
            raise ValueError(f"ParticipantConfig.rest_probability must be in [0, 1), got {self.rest_probability}")
        for name in ("ramp_s", "hold_s"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"ParticipantConfig.{name} must satisfy 0 < low <= high, got {(lo, hi)}")
        if self.wobble_fraction < 0:
            raise ValueError(f"ParticipantConfig.wobble_fraction must be >= 0, got {self.wobble_fraction}")
        if not self.admittance_damping_n_s_m > 0:
            raise ValueError(
                f"ParticipantConfig.admittance_damping_n_s_m must be > 0, got {self.admittance_damping_n_s_m}"
            )
        if not self.v_max_m_s > 0:
            raise ValueError(f"ParticipantConfig.v_max_m_s must be > 0, got {self.v_max_m_s}")
        if len(self.workspace_center_m) != 3 or not np.all(np.isfinite(self.workspace_center_m)):
            raise ValueError(f"ParticipantConfig.workspace_center_m must be 3 finite numbers, got {self.workspace_center_m}")
        if len(self.workspace_half_extent_m) != 3 or not all(h > 0 for h in self.workspace_half_extent_m):
            raise ValueError(
                f"ParticipantConfig.workspace_half_extent_m must be 3 positive numbers, got {self.workspace_half_extent_m}"
            )
        if not self.mains_hz > 0:
            raise ValueError(f"ParticipantConfig.mains_hz must be > 0, got {self.mains_hz}")

    def samples_per_solve(self, fs_hz: float) -> int:
        """EMG samples per sharing solve; ``fs_hz`` must be a whole multiple of ``share_rate_hz``."""
        ratio = fs_hz / self.share_rate_hz
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(
                f"EMG rate {fs_hz:g} Hz is not a whole multiple of ParticipantConfig.share_rate_hz "
                f"{self.share_rate_hz:g} Hz"
            )
        return int(round(ratio))


def _ro(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class NeuromuscularParams:
    """Per-person neural, electrode and sensor properties (independent of the arm backend).

    Attributes
    ----------
    a_min : ndarray, shape (M,)
        Resting activation per muscle.
    cocontraction : float
        ``kappa``: activation floor added per unit effort (see ``sharing``).
    tau_act_s, tau_deact_s : float
        Activation and deactivation time constants (Thelen 2003 form), s.
    emd_s : float
        Electromechanical delay from activation to force, s.
    emg_shape : ndarray, shape (M,)
        ``A`` of the activation-EMG relation ``a = (exp(A e) - 1) / (exp(A) - 1)``
        (Lloyd & Besier 2003), in [-3, 0): EMG amplitude grows convexly with force.
    motor_noise_cv : float
        Coefficient of variation of signal-dependent noise on the excitation.
    electrode_gain_mv : ndarray, shape (C,), mV
        EMG RMS at full activation of the muscle under the electrode.
    electrode_noise_mv : ndarray, shape (C,), mV
        RMS of the amplifier/electrode noise.
    hum_mv : ndarray, shape (C,), mV
        Amplitude of the mains hum.
    electrode_posture_gain : ndarray, shape (C, 4), 1/rad
        Log-change of each electrode's gain per radian of each joint angle away from the
        start posture: the muscle moves and changes shape under a skin electrode, so the
        same activation gives a different surface amplitude in another posture (e.g.
        Rainoldi et al. 2000; Doheny et al. 2008).
    band_hz : tuple[float, float]
        Corner frequencies of the surface-EMG spectrum (2nd-order band-pass), Hz.
    goniometer_noise_deg, imu_noise_deg : float
        White noise of the angle sensors, deg.
    imu_drift_deg_sqrt_s : float
        Random-walk drift of the IMU Euler angles, deg / sqrt(s).
    force_noise_n : float
        White noise of the force sensor, N.
    """

    a_min: np.ndarray
    cocontraction: float
    tau_act_s: float
    tau_deact_s: float
    emd_s: float
    emg_shape: np.ndarray
    motor_noise_cv: float
    electrode_gain_mv: np.ndarray
    electrode_noise_mv: np.ndarray
    hum_mv: np.ndarray
    electrode_posture_gain: np.ndarray
    band_hz: tuple[float, float] = (20.0, 350.0)
    goniometer_noise_deg: float = 0.4
    imu_noise_deg: float = 0.3
    imu_drift_deg_sqrt_s: float = 0.05
    force_noise_n: float = 0.15

    def __post_init__(self) -> None:
        for name in ("a_min", "emg_shape", "electrode_gain_mv", "electrode_noise_mv", "hum_mv"):
            arr = _ro(getattr(self, name))
            if arr.ndim != 1 or not np.all(np.isfinite(arr)):
                raise ValueError(f"NeuromuscularParams.{name} must be a finite 1-D array")
            object.__setattr__(self, name, arr)
        pg = _ro(self.electrode_posture_gain)
        if pg.shape != (self.electrode_gain_mv.shape[0], 4) or not np.all(np.isfinite(pg)):
            raise ValueError(
                f"NeuromuscularParams.electrode_posture_gain must be a finite (C, 4) array, got shape {pg.shape}"
            )
        object.__setattr__(self, "electrode_posture_gain", pg)
        if np.any(self.a_min < 0) or np.any(self.a_min >= 0.2):
            raise ValueError("NeuromuscularParams.a_min must lie in [0, 0.2)")
        if np.any(self.emg_shape >= 0) or np.any(self.emg_shape < -3):
            raise ValueError("NeuromuscularParams.emg_shape must lie in [-3, 0)")
        for name in ("tau_act_s", "tau_deact_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"NeuromuscularParams.{name} must be > 0")
        if self.emd_s < 0:
            raise ValueError("NeuromuscularParams.emd_s must be >= 0")
        if not 0 <= self.cocontraction <= 0.5:
            raise ValueError("NeuromuscularParams.cocontraction must lie in [0, 0.5]")

    @classmethod
    def sample(cls, rng: np.random.Generator, n_muscles: int, n_channels: int) -> NeuromuscularParams:
        """Draw one person's properties (ranges in ``docs/participant.md``)."""
        return cls(
            a_min=rng.uniform(0.01, 0.03, n_muscles),
            cocontraction=float(rng.uniform(0.04, 0.20)),
            tau_act_s=float(rng.uniform(0.010, 0.020)),
            tau_deact_s=float(rng.uniform(0.030, 0.060)),
            emd_s=float(rng.uniform(0.010, 0.030)),
            emg_shape=rng.uniform(-2.5, -0.3, n_muscles),
            motor_noise_cv=float(rng.uniform(0.03, 0.08)),
            electrode_gain_mv=np.clip(rng.lognormal(np.log(0.8), 0.35, n_channels), 0.25, 2.5),
            electrode_noise_mv=rng.uniform(0.002, 0.008, n_channels),
            hum_mv=rng.uniform(0.002, 0.02, n_channels),
            electrode_posture_gain=rng.normal(0.0, 0.25, (n_channels, 4)),
            band_hz=(float(rng.uniform(15.0, 30.0)), float(rng.uniform(250.0, 400.0))),
            goniometer_noise_deg=float(rng.uniform(0.2, 0.8)),
            imu_noise_deg=float(rng.uniform(0.2, 0.6)),
            imu_drift_deg_sqrt_s=float(rng.uniform(0.02, 0.10)),
            force_noise_n=float(rng.uniform(0.05, 0.30)),
        )

    def summary(self) -> dict[str, float]:
        """JSON-friendly headline values (for recording metadata)."""
        return {
            "cocontraction": round(self.cocontraction, 4),
            "tau_act_s": round(self.tau_act_s, 4),
            "tau_deact_s": round(self.tau_deact_s, 4),
            "emd_s": round(self.emd_s, 4),
            "motor_noise_cv": round(self.motor_noise_cv, 4),
        }
