"""A simulated participant: one seeded person, recorded sessions and a closed-loop stream."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from myocollab.config import ANGLE_NAMES, FORCE_NAMES, MUSCLE_NAMES
from myocollab.data.recording import Recording
from myocollab.sim.participant.backends import make_arm
from myocollab.sim.participant.config import NeuromuscularParams, ParticipantConfig
from myocollab.sim.participant.protocol import AdmittanceRobot, FreeGuidingProtocol
from myocollab.sim.participant.stream import ParticipantStream

#: Version of the simulator's model, stored in recording metadata.
SIMULATOR_VERSION = 1

# Spawn keys of the participant's seed sequence.
_KEY_ARM, _KEY_TRAITS, _KEY_SESSION, _KEY_PROTOCOL = 0, 1, 2, 3


def _check_seed(value: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or int(value) < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


class Participant:
    """One simulated person: arm mechanics, muscles, electrodes and sensors fixed by ``seed``.

    Parameters
    ----------
    seed : int
        Identity of the person (>= 0). Same seed -> same person; another seed -> another one.
    arm : str
        Arm backend name (``"light"``, or ``"myoarm"`` when installed); see ``backends``.
    config : ParticipantConfig, optional
        Protocol and set-up (defaults to ``ParticipantConfig()``).

    Notes
    -----
    The simulator knows nothing of any force model: it only produces what the sensors of
    section 2.1.1 would record.
    """

    def __init__(self, seed: int, arm: str = "light", config: ParticipantConfig | None = None) -> None:
        self.seed = _check_seed(seed, "seed")
        self.arm_name = arm
        self.config = config or ParticipantConfig()
        self.arm = make_arm(arm, np.random.default_rng(self._seq(_KEY_ARM)))
        if tuple(self.arm.recorded_muscles) != MUSCLE_NAMES:
            raise ValueError(
                f"arm backend {arm!r} records {self.arm.recorded_muscles}, expected {MUSCLE_NAMES}"
            )
        self.traits = NeuromuscularParams.sample(
            np.random.default_rng(self._seq(_KEY_TRAITS)), len(self.arm.muscle_names), len(MUSCLE_NAMES)
        )

    def _seq(self, *key: int) -> np.random.SeedSequence:
        return np.random.SeedSequence(entropy=self.seed, spawn_key=key)

    def body_summary(self) -> dict[str, float]:
        """Headline anthropometry of the arm backend (empty when the backend offers none)."""
        params = getattr(self.arm, "params", None)
        summary = getattr(params, "summary", None)
        if not callable(summary):
            return {}
        out = summary()
        return {str(k): float(v) for k, v in out.items()} if isinstance(out, dict) else {}

    # ------------------------------------------------------------------ workspace
    @property
    def workspace_center_m(self) -> np.ndarray:
        """Centre of the comfortable workspace (start pose of the hand), robot base frame, m."""
        return np.asarray(self.config.workspace_center_m, dtype=np.float64).copy()

    @property
    def workspace_half_extent_m(self) -> np.ndarray:
        """Half side lengths of the box around the centre that the person reaches, m."""
        return np.asarray(self.config.workspace_half_extent_m, dtype=np.float64).copy()

    # ------------------------------------------------------------------ streaming
    def stream(self, session_seed: int, fs_hz: float = 1000.0) -> ParticipantStream:
        """A closed-loop stream of session ``session_seed`` at ``fs_hz`` (already reset).

        Same (seed, session_seed) -> same electrode placement, sensor biases and noise.
        """
        session_seed = _check_seed(session_seed, "session_seed")
        return ParticipantStream(self.arm, self.traits, self.config, fs_hz, self._seq(_KEY_SESSION, session_seed))

    def simulate_session(
        self,
        seconds: float,
        session_seed: int,
        fs_hz: float = 1000.0,
        progress: Callable[[int, int], None] | None = None,
    ) -> Recording:
        """Record one free-guiding session (section 2.1.1) of ``seconds`` s.

        The person guides the robot with forces of varying size (up to
        ``config.force_max_n``) and direction; the robot follows through an admittance
        inside the workspace box; the arm posture follows the hand by inverse kinematics.
        Built on :class:`ParticipantStream` (one ``step`` per sharing sub-step).

        Parameters
        ----------
        seconds : float
            Duration, s (> 0).
        session_seed : int
            Which session of this person (>= 0).
        fs_hz : float
            Sample rate, Hz; a whole multiple of ``config.share_rate_hz``.
        progress : callable, optional
            Called as ``progress(samples_done, samples_total)`` about every 1 % of the session.

        Returns
        -------
        Recording
            ``emg`` (n, 6) mV, ``angles`` (n, 4) deg, ``force`` (n, 3) N (force-sensor
            reading); ``meta`` with participant, session, source ``"simulated"``, arm, seeds.
        """
        if not (np.isfinite(seconds) and seconds > 0):
            raise ValueError(f"seconds must be a positive finite duration, got {seconds!r}")
        chunk = self.config.samples_per_solve(fs_hz)
        session_seed = _check_seed(session_seed, "session_seed")
        stream = self.stream(session_seed, fs_hz)
        protocol = FreeGuidingProtocol(self.config, np.random.default_rng(self._seq(_KEY_PROTOCOL, session_seed)))
        robot = AdmittanceRobot(self.config)
        n_total = int(round(seconds * fs_hz))
        if n_total < 1:
            raise ValueError(f"seconds={seconds} at fs_hz={fs_hz} gives no samples")
        emg = np.empty((n_total, len(MUSCLE_NAMES)))
        angles = np.empty((n_total, len(ANGLE_NAMES)))
        force = np.empty((n_total, len(FORCE_NAMES)))
        pos = self.workspace_center_m
        dt = 1.0 / fs_hz
        report_every = max(n_total // 100, 1)
        next_report = report_every
        k = 0
        out_of_reach = 0
        while k < n_total:
            n = min(chunk, n_total - k)
            demand = protocol.demand(k * dt, pos)
            out = stream.step(pos, demand, n)
            emg[k : k + n] = out.emg
            angles[k : k + n] = out.angles_deg
            force[k : k + n] = out.force_measured_n
            out_of_reach += not out.in_reach
            pos = robot.move(out.hand_pos_m, out.force_measured_n.mean(axis=0), n * dt)
            k += n
            if progress is not None and (k >= next_report or k == n_total):
                progress(k, n_total)
                next_report = k + report_every
        warnings: list[str] = []
        if out_of_reach:
            warnings.append(f"{out_of_reach} sub-steps had the hand out of reach (projected onto reach)")
        return Recording(
            t=np.arange(n_total) / fs_hz,
            emg=emg,
            fs_hz=fs_hz,
            angles=angles,
            force=force,
            emg_names=MUSCLE_NAMES,
            angle_names=ANGLE_NAMES,
            force_names=FORCE_NAMES,
            meta={
                "participant": f"sim{self.seed}",
                "session": f"s{session_seed}",
                "source": "simulated",
                "arm": self.arm_name,
                "seeds": {"participant": self.seed, "session": session_seed},
                "protocol": "free_guiding",
                "simulator_version": SIMULATOR_VERSION,
                "body": self.body_summary(),
                "neuromuscular": self.traits.summary(),
                "warnings": warnings,
            },
        )
