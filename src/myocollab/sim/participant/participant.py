"""A simulated participant: one seeded person, recorded sessions and a closed-loop stream."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from myocollab.config import ANGLE_NAMES, EMG_FS_HZ, FORCE_NAMES, MUSCLE_NAMES
from myocollab.data.recording import Recording
from myocollab.rig import Rig, RigParticipant, Timing
from myocollab.sim.participant.backends import make_arm
from myocollab.sim.participant.config import NeuromuscularParams, ParticipantConfig
from myocollab.sim.participant.protocol import (
    PROTOCOLS,
    AdmittanceRobot,
    FreeGuidingProtocol,
    Workstation,
    WorkstationProtocol,
)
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
        #: EMG channel names of this person's electrodes: the paper's six (``config.MUSCLE_NAMES``),
        #: then any further electrodes of the arm backend (e.g. ``"myoarm+bra+trilat"``).
        self.emg_names: tuple[str, ...] = tuple(self.arm.recorded_muscles)
        if self.emg_names[: len(MUSCLE_NAMES)] != MUSCLE_NAMES:
            raise ValueError(
                f"arm backend {arm!r} records {self.arm.recorded_muscles}, expected {MUSCLE_NAMES} first"
            )
        self.traits = NeuromuscularParams.sample(
            np.random.default_rng(self._seq(_KEY_TRAITS)), len(self.arm.muscle_names), len(self.emg_names)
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

    def workstation(self, start_offset_m: tuple[float, float, float] = (0.300, 0.200, 0.040)) -> Workstation:
        """The peg-in-hole workstation of section 4.1 in this person's workspace frame.

        The handle positions match the assembly environment's mapping of its handle into the
        participant's workspace (``workspace_center + (p - midpoint(start, hole))``).
        """
        c = self.workspace_center_m
        return Workstation.peg_in_hole((float(c[0]), float(c[1]), float(c[2])), start_offset_m)

    def task_postures(
        self, workstation: Workstation | None = None, grid: tuple[int, int, int] = (9, 7, 5)
    ) -> tuple[np.ndarray, tuple[str, ...]]:
        """Joint angles (P, 4) deg over a grid of the task box (inverse kinematics), and their names.

        The postures the assembly task asks of this person (noise-free, no sensor bias); the
        target of ``myocollab data coverage --task-participant``. Unreachable grid points are
        left out.
        """
        ws = workstation if workstation is not None else self.workstation()
        low, high = ws.task_box_m()
        axes = [np.linspace(low[i], high[i], grid[i]) for i in range(3)]
        q = self.arm.inverse_kinematics(np.asarray(ws.start_m, dtype=np.float64))
        out = []
        for x in axes[0]:
            for y in axes[1]:
                for z in axes[2]:
                    target = np.array([x, y, z])
                    q = self.arm.inverse_kinematics(target, q)
                    if float(np.max(np.abs(self.arm.hand_position(q) - target))) < 1e-3:
                        out.append(np.degrees(q))
        return np.asarray(out, dtype=np.float64).reshape(-1, len(ANGLE_NAMES)), ANGLE_NAMES

    def _session_rig(self, rig: Rig | None, fs_hz: float | None, session_seed: int) -> Rig:
        """The rig of one recorded session: ``rig`` (checked against this person and ``fs_hz``)
        with this session, or a default rig of this person at ``fs_hz``."""
        if rig is None:
            fs = EMG_FS_HZ if fs_hz is None else float(fs_hz)
            return Rig(timing=Timing(emg_fs_hz=fs, angle_fs_hz=fs),
                       participant=RigParticipant(self.seed, self.arm_name, session_seed))
        bad = []
        if rig.participant.seed != self.seed:
            bad.append(f"participant seed: rig {rig.participant.seed} vs this person {self.seed}")
        if rig.participant.arm != self.arm_name:
            bad.append(f"arm: rig {rig.participant.arm!r} vs this person {self.arm_name!r}")
        if fs_hz is not None and float(fs_hz) != rig.timing.emg_fs_hz:
            bad.append(f"EMG rate: rig {rig.timing.emg_fs_hz:g} Hz vs fs_hz={float(fs_hz):g} Hz")
        if bad:
            raise ValueError(f"simulate_session: the rig does not describe this session ({'; '.join(bad)})")
        return rig.with_participant(session=session_seed)

    # ------------------------------------------------------------------ streaming
    def stream(self, session_seed: int, fs_hz: float = EMG_FS_HZ) -> ParticipantStream:
        """A closed-loop stream of session ``session_seed`` at ``fs_hz`` (already reset).

        Same (seed, session_seed) -> same electrode placement, sensor biases and noise.
        """
        session_seed = _check_seed(session_seed, "session_seed")
        return ParticipantStream(self.arm, self.traits, self.config, fs_hz, self._seq(_KEY_SESSION, session_seed))

    def simulate_session(
        self,
        seconds: float,
        session_seed: int,
        fs_hz: float | None = None,
        progress: Callable[[int, int], None] | None = None,
        protocol: str = "workstation",
        workstation: Workstation | None = None,
        rig: Rig | None = None,
    ) -> Recording:
        """Record one calibration session (section 2.1.1) of ``seconds`` s.

        The person guides the robot with forces of varying size (up to
        ``config.force_max_n``) and direction; the robot follows through an admittance
        inside virtual walls; the arm posture follows the hand by inverse kinematics.
        Built on :class:`ParticipantStream` (one ``step`` per sharing sub-step).

        ``protocol="workstation"`` (default): at the assembly workstation
        (:class:`~myocollab.sim.participant.protocol.WorkstationProtocol`; sweeps between the
        task's start and hole, holds at both ends and at insertion height, pushes in every
        direction, free roaming, at the workstation's calibration admittance), starting at the
        task's start pose. ``protocol="free_guiding"``: the earlier free-guiding protocol
        around the workspace centre (``FreeGuidingProtocol``).

        Parameters
        ----------
        seconds : float
            Duration, s (> 0).
        session_seed : int
            Which session of this person (>= 0).
        fs_hz : float, optional
            Sample rate, Hz; a whole multiple of ``config.share_rate_hz``. Default: the rig's
            EMG rate, else ``myocollab.config.EMG_FS_HZ``; one given with a rig must equal it.
        progress : callable, optional
            Called as ``progress(samples_done, samples_total)`` about every 1 % of the session.
        protocol : {"workstation", "free_guiding"}
        workstation : Workstation, optional
            The workstation of ``protocol="workstation"`` (default: the peg-in-hole task of
            section 4.1 centred on this person's workspace, :meth:`workstation`).
        rig : myocollab.rig.Rig, optional
            The run's rig; its participant must be this person (seed and arm). Stored in
            ``meta["rig"]`` with this session; without one, a rig of this person, session and
            rate with the default limits is stored.

        Returns
        -------
        Recording
            ``emg`` (n, 6) mV, ``angles`` (n, 4) deg, ``force`` (n, 3) N (force-sensor
            reading); ``meta`` with participant, session, source ``"simulated"``, arm, seeds, rig.
        """
        if not (np.isfinite(seconds) and seconds > 0):
            raise ValueError(f"seconds must be a positive finite duration, got {seconds!r}")
        session_seed = _check_seed(session_seed, "session_seed")
        fs = float(fs_hz) if fs_hz is not None else (rig.timing.emg_fs_hz if rig is not None else EMG_FS_HZ)
        chunk = self.config.samples_per_solve(fs)
        rig = self._session_rig(rig, fs_hz, session_seed)
        fs_hz = rig.timing.emg_fs_hz
        if protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
        stream = self.stream(session_seed, fs_hz)
        rng = np.random.default_rng(self._seq(_KEY_PROTOCOL, session_seed))
        ws: Workstation | None = None
        proto: FreeGuidingProtocol | WorkstationProtocol
        if protocol == "workstation":
            ws = workstation if workstation is not None else self.workstation()
            proto = WorkstationProtocol(self.config, rng, ws)
            low, high = ws.walls_m()
            robot = AdmittanceRobot(self.config, ws.admittance_damping_n_s_m, low, high)
            pos = np.asarray(ws.start_m, dtype=np.float64)
            stream.reset(pos, trial=0)
        else:
            proto = FreeGuidingProtocol(self.config, rng)
            robot = AdmittanceRobot(self.config)
            pos = self.workspace_center_m
        n_total = int(round(seconds * fs_hz))
        if n_total < 1:
            raise ValueError(f"seconds={seconds} at fs_hz={fs_hz} gives no samples")
        emg = np.empty((n_total, len(self.emg_names)))
        angles = np.empty((n_total, len(ANGLE_NAMES)))
        force = np.empty((n_total, len(FORCE_NAMES)))
        hand = np.empty((n_total // chunk + 1, 3))
        dt = 1.0 / fs_hz
        report_every = max(n_total // 100, 1)
        next_report = report_every
        k = 0
        n_steps = 0
        out_of_reach = 0
        while k < n_total:
            n = min(chunk, n_total - k)
            demand = proto.demand(k * dt, pos)
            out = stream.step(pos, demand, n)
            emg[k : k + n] = out.emg
            angles[k : k + n] = out.angles_deg
            force[k : k + n] = out.force_measured_n
            hand[n_steps] = out.hand_pos_m
            n_steps += 1
            out_of_reach += not out.in_reach
            if not getattr(proto, "holding", False):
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
            emg_names=self.emg_names,
            angle_names=ANGLE_NAMES,
            force_names=FORCE_NAMES,
            meta={
                "participant": f"sim{self.seed}",
                "session": f"s{session_seed}",
                "source": "simulated",
                "arm": self.arm_name,
                "seeds": {"participant": self.seed, "session": session_seed},
                "protocol": protocol,
                "workstation": ws.to_dict() if ws is not None else None,
                "protocol_time_s": {k: round(v, 2) for k, v in getattr(proto, "time_in", {}).items()},
                "hand_position_m": _hand_summary(hand[:n_steps]),
                "simulator_version": SIMULATOR_VERSION,
                "rig": rig.to_dict(),
                "body": self.body_summary(),
                "neuromuscular": self.traits.summary(),
                "warnings": warnings,
            },
        )


def _hand_summary(hand: np.ndarray) -> dict[str, list[float]]:
    """5th / 50th / 95th percentile and extremes of the hand position per axis, m (metadata)."""
    if hand.shape[0] == 0:
        return {}
    q = np.percentile(hand, [0, 5, 50, 95, 100], axis=0)
    return {k: [round(float(v), 4) for v in row] for k, row in zip(("min", "p5", "p50", "p95", "max"), q, strict=True)}
