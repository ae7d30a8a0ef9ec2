"""Cross-stage configuration: rates, EMG feature settings and the safety limits.

The numbers here are the one definition of each fact of the set-up; a run bundles them in a
:class:`myocollab.rig.Rig` (built at the edge, stored in every artifact; see ``docs/rig.md``).

Each stage keeps its own frozen config dataclass in its package (``force.config``,
``sim.assembly.config`` ...); what more than one stage must agree on lives here, once.
Names carry units. Rates are checked when a config is built, so an inconsistent set of
rates fails at construction rather than deep inside a run.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Per-axis robot velocity limit (constraint C1 of Eq. 17), m/s.
V_MAX_M_S: float = 0.02
#: Contact (or estimated) force above which motion stops at once, N.
F_STOP_N: float = 50.0
#: Default number of control cycles without a fresh input that stop motion.
WATCHDOG_CYCLES: int = 2
#: Default EMG sample rate of the simulated participant, Hz.
EMG_FS_HZ: float = 1000.0
#: Default joint-angle sample rate, Hz (the simulator and aligned recordings: the EMG rate).
ANGLE_FS_HZ: float = EMG_FS_HZ
#: Default rate of the force models' input features, Hz.
MODEL_RATE_HZ: float = 100.0
#: Default control cycle, s.
CONTROL_CYCLE_S: float = 0.05
#: Default onset of the descent deadband (an estimated-path deviation, ``control.deadband``), N of
#: downward force: ``assembly compare --deadband-down`` and the runtime's ``deadband_down_n``.
DEADBAND_DOWN_N: float = 4.0
#: Default physics step of the simulated world, s.
PHYSICS_STEP_S: float = 0.002

#: Canonical names of the four joint angles of a recording (degrees).
ANGLE_NAMES: tuple[str, ...] = ("elbow", "shoulder_x", "shoulder_y", "shoulder_z")
#: Canonical names of the three force axes (N, robot base frame).
FORCE_NAMES: tuple[str, ...] = ("fx", "fy", "fz")
#: The six recorded muscles of the paper, in EMG channel order emg1..emg6.
MUSCLE_NAMES: tuple[str, ...] = (
    "biceps",
    "triceps",
    "deltoid_anterior",
    "deltoid_posterior",
    "pectoralis_major",
    "infraspinatus",
)


def _whole_multiple(big: float, small: float) -> bool:
    ratio = big / small
    return abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio)


@dataclass(frozen=True)
class FeatureConfig:
    """EMG amplitude features (Eq. 1-2) and their decimation to the model rate.

    Attributes
    ----------
    rms_window : int
        N of Eq. 1, samples of the moving RMS window (paper: 64).
    lpf_zeta : float
        zeta of Eq. 2, weight of the first-order low-pass (paper: 0.00628), in (0, 1].
    model_rate_hz : float
        Rate at which features are handed to the force models, Hz. The EMG rate must be a
        whole multiple of it (checked by :meth:`decimation`).
    denoise : bool
        Apply the causal band-pass/notch before the RMS.
    bandpass_hz : tuple[float, float]
        Band-pass corners, Hz (clipped below Nyquist of the EMG rate).
    notch_hz : tuple[float, ...]
        Mains notch frequencies, Hz (empty for none).
    notch_q : float
        Quality factor of each notch.
    bandpass_order : int
        Butterworth order of the band-pass.
    """

    rms_window: int = 64
    lpf_zeta: float = 0.00628
    model_rate_hz: float = MODEL_RATE_HZ
    denoise: bool = True
    bandpass_hz: tuple[float, float] = (20.0, 450.0)
    notch_hz: tuple[float, ...] = (50.0,)
    notch_q: float = 30.0
    bandpass_order: int = 4

    def __post_init__(self) -> None:
        if self.rms_window < 1:
            raise ValueError(f"FeatureConfig.rms_window must be >= 1, got {self.rms_window}")
        if not 0.0 < self.lpf_zeta <= 1.0:
            raise ValueError(f"FeatureConfig.lpf_zeta must be in (0, 1], got {self.lpf_zeta}")
        if self.model_rate_hz <= 0:
            raise ValueError(f"FeatureConfig.model_rate_hz must be > 0, got {self.model_rate_hz}")
        lo, hi = self.bandpass_hz
        if not 0 < lo < hi:
            raise ValueError(f"FeatureConfig.bandpass_hz must satisfy 0 < low < high, got {self.bandpass_hz}")

    def decimation(self, fs_hz: float) -> int:
        """Integer factor from an EMG rate ``fs_hz`` to :attr:`model_rate_hz`.

        Raises ``ValueError`` when ``fs_hz`` is not a whole multiple of the model rate.
        """
        if fs_hz < self.model_rate_hz or not _whole_multiple(fs_hz, self.model_rate_hz):
            raise ValueError(
                f"EMG rate {fs_hz:g} Hz is not a whole multiple of the model rate "
                f"{self.model_rate_hz:g} Hz; resample the recording or set model_rate_hz"
            )
        return int(round(fs_hz / self.model_rate_hz))


@dataclass(frozen=True)
class SafetyLimits:
    """Limits that every path able to command motion enforces.

    Attributes
    ----------
    v_max_m_s : float
        Per-axis velocity clamp, m/s (C1 of Eq. 17).
    f_stop_n : float
        Contact or estimated force magnitude that stops motion at once, N.
    watchdog_cycles : int
        Stop when no fresh input arrived within this many control cycles.
    """

    v_max_m_s: float = V_MAX_M_S
    f_stop_n: float = F_STOP_N
    watchdog_cycles: int = WATCHDOG_CYCLES

    def __post_init__(self) -> None:
        if not self.v_max_m_s > 0:
            raise ValueError(f"SafetyLimits.v_max_m_s must be > 0, got {self.v_max_m_s}")
        if not self.f_stop_n > 0:
            raise ValueError(f"SafetyLimits.f_stop_n must be > 0, got {self.f_stop_n}")
        if self.watchdog_cycles < 1:
            raise ValueError(f"SafetyLimits.watchdog_cycles must be >= 1, got {self.watchdog_cycles}")
