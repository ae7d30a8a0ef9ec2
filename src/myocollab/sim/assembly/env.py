"""Gymnasium environment ``myocollab/CollabAssembly-v0``: collaborative peg-in-hole.

The environment only wires the parts together (dm_control's physics / task split):

1. the agent's action is a robot velocity (3,) m/s, passed through the shared safety rule
   :class:`myocollab.safety.SafetyRule` (``self.safety_rule``, the runtime's rule: clip to
   +-0.02 m/s; NaN/inf -> zero and ``info["action_nonfinite"] = True``; zero after a non-finite
   force estimate or ``watchdog_cycles`` cycles without EMG; ``info["safety_flags"]``);
2. :class:`~myocollab.sim.assembly.physics.AssemblyPhysics` executes it for one control cycle
   (50 ms) and reports the peak peg-fixture contact force;
3. the task rules (:mod:`~myocollab.sim.assembly.task`): contact force > 50 N stops the trial
   (terminated, failed), and so does a force estimate above 50 N (the runtime safety rule);
   insertion > 10 mm is success (terminated); 30 s is truncation;
4. the :class:`~myocollab.sim.assembly.operator.SimulatedOperator` perceives the robot and
   pushes the handle;
5. the hand force reaches the controller either through the participant's arm
   (``force_path="estimated"``: :class:`myocollab.sim.participant.Participant` turns it into
   EMG and joint angles, a :class:`myocollab.interfaces.ForceSource` estimates it back) or as
   the true force plus sensor noise (``force_path="true"``: tests, ablations, fast benchmarks);
6. observation ``[F_d, dF_d]`` (6,) N; reward from the expert reward (Eq. 13, 16, 18) of
   :class:`myocollab.skill.reward.ExpertReward` on the observed force and the commanded velocity.

All randomness comes from ``self.np_random`` (seeded by ``reset(seed=...)``): a per-episode
generator for the operator's motor noise and one for the sensor noise are drawn from it.
The participant's identity (operator habits, arm) comes from ``participant_seed``.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from myocollab.config import EMG_FS_HZ, SafetyLimits
from myocollab.interfaces import ForceSource, ObsLayout
from myocollab.rig import Rig, RigParticipant, Timing
from myocollab.safety import SafetyRule, Stop
from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.sim.assembly.operator import OperatorParams, SimulatedOperator
from myocollab.sim.assembly.physics import AssemblyPhysics
from myocollab.sim.assembly.task import TrialRecord, assembly_error_mm

# plain ints for the step (IntFlag arithmetic costs microseconds per operation)
_FORCE, _NONFINITE_VELOCITY, _CLAMPED = int(Stop.FORCE), int(Stop.NONFINITE_VELOCITY), int(Stop.CLAMPED)

__all__ = ["CollabAssemblyEnv", "NullReward", "RewardModel", "default_criteria", "DEFAULT_CRITERIA_SEED", "DEFAULT_CRITERIA_N"]

#: Seed and number of the simulated demonstrations the default skill criteria come from.
DEFAULT_CRITERIA_SEED = 0
DEFAULT_CRITERIA_N = 5
#: Bound of the observation space per element, N (observations are clipped to it).
OBS_LIMIT_N = ObsLayout.limit
#: Participant of the environment when neither a rig nor participant arguments are given.
_DEFAULT_PARTICIPANT = RigParticipant(seed=0, arm="light", session=1)


class RewardModel(Protocol):
    """What the environment needs of a reward (``skill.reward.ExpertReward`` satisfies it)."""

    def reset(self) -> None: ...

    def step(self, force_n: np.ndarray, velocity_m_s: np.ndarray) -> Any: ...


class _NullTerms:
    total = 0.0

    def __init__(self) -> None:
        self.total_axes = np.zeros(3)

    def as_dict(self) -> dict[str, Any]:
        return {}


class NullReward:
    """A reward model that always returns 0 (demonstrations, speed benchmarks, pure data collection)."""

    def reset(self) -> None:
        """Nothing to forget."""

    def step(self, force_n: np.ndarray, velocity_m_s: np.ndarray) -> _NullTerms:
        """Zero reward, empty terms."""
        return _NullTerms()


@functools.lru_cache(maxsize=4)
def default_criteria(config: AssemblyConfig | None = None) -> Any:
    """Skill criteria used when the environment is given none.

    Extracted (``myocollab.skill.criteria.extract_skill``) from
    :data:`DEFAULT_CRITERIA_N` leader-follower demonstrations simulated with seed
    :data:`DEFAULT_CRITERIA_SEED` (``simulate_demos``) in ``config``'s world; computed once per
    process and cached.
    """
    from myocollab.sim.assembly.demos import simulate_demos
    from myocollab.skill.criteria import extract_skill

    cfg = config if config is not None else AssemblyConfig()
    demos = simulate_demos(DEFAULT_CRITERIA_N, seed=DEFAULT_CRITERIA_SEED, config=cfg)
    return extract_skill(demos, cfg.control_cycle_s)


def _resolve_rig(
    rig: Rig | None, config: AssemblyConfig | None, seed: int | None, arm: str | None, session: int | None
) -> Rig:
    """The environment's rig: ``rig`` checked against ``config`` and the participant arguments,
    or one built from them (the default EMG rate, ``config``'s timing and limits)."""
    given = {"seed": seed, "arm": arm, "session": session}
    if rig is None:
        cfg = config if config is not None else AssemblyConfig()
        d = _DEFAULT_PARTICIPANT
        part = RigParticipant(
            seed=d.seed if seed is None else int(seed),
            arm=d.arm if arm is None else str(arm),
            session=d.session if session is None else int(session),
        )
        timing = Timing(emg_fs_hz=EMG_FS_HZ, angle_fs_hz=EMG_FS_HZ, control_cycle_s=cfg.control_cycle_s,
                        physics_step_s=cfg.physics_dt_s)
        try:
            return Rig(timing, SafetyLimits(cfg.v_max_m_s, cfg.f_stop_n), part)
        except ValueError as exc:
            raise ValueError(f"CollabAssemblyEnv: the config's timing does not fit the rig rules ({exc})") from exc
    if config is not None:
        config.check_rig(rig)
    bad = [
        f"participant_{k}: argument {v!r} vs rig {getattr(rig.participant, k)!r}"
        for k, v in given.items()
        if v is not None and v != getattr(rig.participant, k)
    ]
    if bad:
        raise ValueError(f"CollabAssemblyEnv: participant arguments disagree with the rig ({'; '.join(bad)})")
    return rig


def _check_criteria_cycle(criteria: Any, cycle_s: float) -> None:
    """Refuse skill criteria computed at another control cycle than the env's (both named)."""
    dt = getattr(criteria, "dt_s", None)
    if dt is not None and not math.isclose(float(dt), cycle_s, rel_tol=1e-9):
        raise ValueError(
            f"skill criteria were computed at a {float(dt):g} s cycle, the environment runs a {cycle_s:g} s cycle; "
            "extract them at the environment's cycle"
        )


class CollabAssemblyEnv(gym.Env[np.ndarray, np.ndarray]):
    """Human-robot collaborative peg-in-hole with a simulated operator.

    Parameters
    ----------
    force_source : ForceSource, optional
        Estimator from EMG/angles to hand force; required for ``force_path="estimated"``.
    rig : myocollab.rig.Rig, optional
        The run's rig: timing (EMG rate, control cycle, physics step), limits (velocity clamp,
        force stop, watchdog cycles of the safety rule) and participant (seed, arm, session).
        When given, ``config`` defaults to ``AssemblyConfig.from_rig(rig)`` (a ``config`` given
        as well must agree with it) and the participant arguments default to the rig's (one
        given as well must agree). Without it the rig is built from ``config`` and the
        participant arguments (:attr:`rig`).
    participant_seed : int, optional
        Identity of the simulated participant (operator habits and arm model); default 0.
    participant_session : int, optional
        On the estimated path, the participant's recording session whose electrode placement,
        gains and sensor biases hold during the trials: the session the force model was
        calibrated in (electrodes stay on between calibration and the task). Each
        ``reset(seed=...)`` is a new trial of that session with its own noise. Default 1.
    participant_arm : str, optional
        Arm backend of the simulated participant (``"light"`` or ``"myoarm"``); default ``"light"``.
    force_path : {"estimated", "true"}, optional
        Default: ``"estimated"`` when a ``force_source`` is given, else ``"true"``.
    config : AssemblyConfig, optional
        World, timing and task rules.
    criteria : SkillCriteria, optional
        Skill criteria of the expert reward, computed once per run from one set of
        demonstrations and passed in (the report scores with the same object, :attr:`criteria`).
        Criteria computed at another control cycle are refused. Default :func:`default_criteria`
        (for a bare ``gymnasium.make``).
    mode : {"assembly", "pretrain"}
        Peg-in-hole, or the X-axis back-and-forth pre-training of section 4.4 (the peg stays
        40 mm above the fixture level, away from it; no success, episodes end by truncation
        or, should the fixture be hit, by the safety stop).
    reward_reading : myocollab.skill.reward.RewardReading, optional
        Span and axis pooling of the expert reward (default: the paper reading, the trial so
        far with the axes averaged, ``myocollab.skill.reward.PAPER_READING``).
    reward : RewardModel, optional
        Replace the expert reward altogether (``reset()`` / ``step(force, velocity)`` returning
        an object with ``total``, ``total_axes`` and ``as_dict()``).
    extra_obs : bool
        Append the peg-tip position relative to the hole (3,) m and the achieved velocity
        (3,) m/s to the observation (not available to a real robot controller).
    reward_velocity : {"commanded", "achieved"}
        Which velocity the reward judges: the sanitised command (default) or the mean achieved one.
    force_warmup_s : float
        On the estimated path, seconds of the participant holding the handle at the start pose
        (with the operator's initial force) that are streamed through the ``ForceSource`` at
        ``reset`` before the trial begins, so its filters and recurrent state have settled (a
        real estimator runs before the robot is released). Default 2 s.
    render_mode : {"rgb_array"}, optional
        Offscreen MuJoCo rendering (set ``MUJOCO_GL=egl`` on headless machines).
    record_signals : bool
        Keep the participant's raw EMG, joint angles and force-sensor reading of every cycle
        (warm-up included) so that :meth:`trial_recording` returns the trial as a
        :class:`~myocollab.data.recording.Recording` (force-model evaluation on task trials).
        On the true-force path the participant's arm is then simulated alongside (the
        controller still sees the true force plus sensor noise).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        force_source: ForceSource | None = None,
        participant_seed: int | None = None,
        force_path: str | None = None,
        participant_session: int | None = None,
        participant_arm: str | None = None,
        config: AssemblyConfig | None = None,
        criteria: Any = None,
        mode: str = "assembly",
        reward: RewardModel | None = None,
        extra_obs: bool = False,
        reward_velocity: str = "commanded",
        render_mode: str | None = None,
        force_warmup_s: float = 2.0,
        record_signals: bool = False,
        reward_reading: Any = None,
        rig: Rig | None = None,
    ) -> None:
        super().__init__()
        if force_path is None:
            force_path = "estimated" if force_source is not None else "true"
        if force_path not in ("estimated", "true"):
            raise ValueError(f"force_path must be 'estimated' or 'true', got {force_path!r}")
        if force_path == "estimated" and force_source is None:
            raise ValueError("force_path='estimated' needs a force_source (a myocollab.interfaces.ForceSource)")
        if mode not in ("assembly", "pretrain"):
            raise ValueError(f"mode must be 'assembly' or 'pretrain', got {mode!r}")
        if reward_velocity not in ("commanded", "achieved"):
            raise ValueError(f"reward_velocity must be 'commanded' or 'achieved', got {reward_velocity!r}")
        if not (np.isfinite(force_warmup_s) and force_warmup_s >= 0):
            raise ValueError(f"force_warmup_s must be >= 0 s, got {force_warmup_s}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.rig = _resolve_rig(rig, config, participant_seed, participant_arm, participant_session)
        self.config = config if config is not None else AssemblyConfig.from_rig(self.rig)
        self.force_source = force_source
        self.force_path = force_path
        self.participant_seed = self.rig.participant.seed
        self.mode = mode
        self.extra_obs = bool(extra_obs)
        self.reward_velocity = reward_velocity
        self.render_mode = render_mode
        self.force_warmup_s = float(force_warmup_s)
        self.physics = AssemblyPhysics(self.config)
        self.operator_params = OperatorParams.sample(self.participant_seed)
        self.operator = SimulatedOperator(self.operator_params, self.config, mode=mode)
        if reward is None:
            from myocollab.skill.reward import ExpertReward

            crit = criteria if criteria is not None else default_criteria(self.config)
            _check_criteria_cycle(crit, self.config.control_cycle_s)
            reward = ExpertReward(crit, reward_reading, dt_s=self.config.control_cycle_s)
            criteria = crit
        #: The skill criteria of the expert reward (None with a replaced ``reward``).
        self.criteria = criteria
        self.reward_model: RewardModel = reward
        self._stream: Any = None
        self._hand_in_reach = True
        self._hand_offset = np.zeros(3)
        self.record_signals = bool(record_signals)
        self._episode_seed: int | None = None
        self._sig: dict[str, list[np.ndarray]] = {"emg": [], "angles": [], "force": []}
        if force_path == "estimated" or self.record_signals:
            from myocollab.sim.participant import Participant

            part = self.rig.participant
            self._n_emg = self.rig.timing.emg_per_cycle  # a whole number: the Rig checked it
            self._participant = Participant(part.seed, arm=part.arm)
            self._stream = self._participant.stream(part.session, fs_hz=self.rig.timing.emg_fs_hz)
            mid = 0.5 * self.physics.start_position_m  # midpoint between start and hole (origin)
            self._hand_offset = np.asarray(self._participant.workspace_center_m, dtype=np.float64) - mid
        #: Named slices of the observation (:class:`myocollab.interfaces.ObsLayout`).
        self.obs_layout = ObsLayout(extra=self.extra_obs)
        self.observation_space = spaces.Box(-OBS_LIMIT_N, OBS_LIMIT_N, shape=(self.obs_layout.size,), dtype=np.float64)
        v = self.config.v_max_m_s
        self.action_space = spaces.Box(-v, v, shape=(3,), dtype=np.float32)
        self._renderer: Any = None
        #: The safety rule of the runtime (same class and limits): trained under, evaluated under.
        self.safety_rule = SafetyRule.from_limits(self.rig.limits)
        self._op_rng = np.random.default_rng(0)
        self._sensor_rng = np.random.default_rng(0)
        self._init_episode_state()

    # ------------------------------------------------------------------ helpers
    def _init_episode_state(self) -> None:
        self.safety_rule.reset()
        self._t = 0.0
        self._k = 0
        self._f_obs = np.zeros(3)
        self._f_true = np.zeros(3)
        self._phase = "accel"
        self._done = False
        self._success = False
        self._safety = False
        self._safety_reason: str | None = None
        self._t_assembled: float | None = None
        self._peak = 0.0
        self._log: dict[str, list[Any]] = {
            k: [] for k in ("t", "ft", "fo", "vc", "va", "p", "fc", "ph", "r")
        }

    def _sense(self, f_true: np.ndarray) -> np.ndarray:
        """The force the controller sees for the operator's true hand force."""
        chunk = None
        if self._stream is not None:
            hand = self.physics.position_m() + self._hand_offset
            chunk = self._stream.step(hand, f_true, self._n_emg)
            self._hand_in_reach = bool(getattr(chunk, "in_reach", True))
            if self.record_signals:
                self._sig["emg"].append(chunk.emg)
                self._sig["angles"].append(chunk.angles_deg)
                self._sig["force"].append(chunk.force_measured_n)
        if self.force_path == "true":
            noise = self.config.force_sensor_noise_n
            return f_true + noise * self._sensor_rng.standard_normal(3)
        assert chunk is not None and self.force_source is not None
        if self.safety_rule.check_fresh("emg", chunk.emg.shape[0] > 0):  # stale: keep the last estimate
            return self._f_obs.copy()
        return np.asarray(self.force_source.update(chunk.emg, chunk.angles_deg), dtype=np.float64).reshape(-1)[:3]

    def _observe(self, est: np.ndarray, latch: bool) -> np.ndarray:
        """Judge the force the controller will see with the safety rule; NaN/inf shown as zero."""
        if math.isfinite(self.safety_rule.check_force(est, latch=latch)):
            return est
        return np.zeros(3)

    def _obs(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        if self.extra_obs:
            return self.obs_layout.pack(f, df, self.physics.position_m(), self.physics.velocity_m_s())
        return self.obs_layout.pack(f, df)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._episode_seed = seed
        seeds = self.np_random.integers(0, 2**63 - 1, size=3)
        self._op_rng = np.random.default_rng(int(seeds[0]))
        self._sensor_rng = np.random.default_rng(int(seeds[1]))
        self.physics.reset()
        self.operator.reset(self.physics.position_m(), self._op_rng)
        self.reward_model.reset()
        self._sig = {"emg": [], "angles": [], "force": []}
        if self.force_path == "estimated":
            assert self.force_source is not None
            self.force_source.reset()
        if self._stream is not None:
            self._stream.reset(self.physics.position_m() + self._hand_offset, trial=int(seeds[2]) % (2**31))
        self._init_episode_state()
        out = self.operator.step(self.physics.position_m(), np.zeros(3), np.zeros(3))
        self._f_true = out.force_n
        self._phase = out.phase
        if self._stream is not None:
            for _ in range(int(round(self.force_warmup_s / self.config.control_cycle_s))):
                self._sense(self._f_true)
        self._f_obs = self._observe(self._sense(self._f_true), latch=False)
        obs = self._obs(self._f_obs, np.zeros(3))
        info = {
            "true_force_n": self._f_true.copy(),
            "position_m": self.physics.position_m(),
            "phase": self._phase,
            "success": False,
            "safety_stop": False,
        }
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("step() called after the episode ended; call reset()")
        v_cmd = np.empty(3)
        flags = self.safety_rule.command(action, v_cmd)
        phys = self.physics
        res = phys.step_cycle(v_cmd)
        self._k += 1
        self._t = self._k * self.config.control_cycle_s
        contact = res.contact_force_max_n
        self._peak = max(self._peak, contact)
        if self.safety_rule.check_contact(contact):  # the safety rule holds in both modes
            self._safety = True
            self._safety_reason = "contact_force"
            phys.hold()
        depth = phys.insertion_depth_m()
        if self.mode == "assembly" and not self._safety and depth > self.config.success_depth_m:
            self._success = True
            self._t_assembled = self._t
        # reward of the action just taken in the state it responded to
        f_state = self._f_obs
        v_rew = v_cmd if self.reward_velocity == "commanded" else res.velocity_mean_m_s
        terms = self.reward_model.step(f_state, v_rew)
        reward = float(terms.total)
        # the operator reacts to the new state
        pos = phys.position_m()
        out = self.operator.step(pos, phys.velocity_m_s(), phys.contact_force_vector_n())
        f_true = out.force_n
        f_obs = self._observe(
            self._sense(f_true),
            latch=self.config.stop_on_estimated_force and not self._safety and not self._success,
        )
        df = f_obs - self._f_obs
        self._f_obs, self._f_true, self._phase = f_obs, f_true, out.phase
        if not self._safety and not self._success and self.safety_rule.latched & _FORCE:
            # as the runtime safety layer does: an implausible force estimate stops the robot
            self._safety = True
            self._safety_reason = "estimated_force"
            phys.hold()
        terminated = self._success or self._safety
        truncated = (not terminated) and self._k >= self.config.max_cycles
        self._done = terminated or truncated
        err = assembly_error_mm(pos)
        lg = self._log
        lg["t"].append(self._t)
        lg["ft"].append(f_true)
        lg["fo"].append(f_obs)
        lg["vc"].append(v_cmd)
        lg["va"].append(res.velocity_mean_m_s)
        lg["p"].append(pos)
        lg["fc"].append(contact)
        lg["ph"].append(out.phase)
        lg["r"].append(reward)
        info: dict[str, Any] = {
            "reward_terms": terms.as_dict(),
            "reward_axes": np.array(terms.total_axes, dtype=np.float64),
            "true_force_n": f_true.copy(),
            "contact_force_n": contact,
            "velocity_cmd": v_cmd.copy(),
            "velocity_achieved": res.velocity_mean_m_s.copy(),
            "position_m": pos,
            "insertion_mm": 1e3 * depth,
            "error_mm": err,
            "phase": out.phase,
            "stage": out.stage,
            "success": self._success,
            "safety_stop": self._safety,
            "safety_reason": self._safety_reason,
            "action_nonfinite": bool(flags & _NONFINITE_VELOCITY),
            "action_clamped": bool(flags & _CLAMPED),
            "safety_flags": flags,
            "t_s": self._t,
            "hand_in_reach": self._hand_in_reach,
        }
        if self._done:
            info["trial"] = self.trial_summary()
        return self._obs(f_obs, df), reward, terminated, truncated, info

    # ------------------------------------------------------------------ records
    def trial_summary(self) -> dict[str, Any]:
        """Assembly time, error (Eq. 29), peak contact force and outcome of the episode so far."""
        return {
            "success": self._success,
            "safety_stop": self._safety,
            "safety_reason": self._safety_reason,
            "assembly_time_s": self._t_assembled,
            "assembly_error_mm": assembly_error_mm(self.physics.position_m()),
            "peak_contact_force_n": self._peak,
            "duration_s": self._t,
        }

    def trial_recording(self) -> Any:
        """The participant's signals of the current (or just finished) trial as a Recording.

        Raw EMG (n, 6) mV, joint angles (n, 4) deg and the force-sensor reading (n, 3) N at
        the rig's EMG rate (``meta["rig"]``), from the start of the warm-up (``meta["warmup_s"]``) to the last cycle. Needs
        ``record_signals=True``.
        """
        if not self.record_signals:
            raise RuntimeError("trial_recording() needs CollabAssemblyEnv(record_signals=True)")
        from myocollab.config import ANGLE_NAMES, FORCE_NAMES, MUSCLE_NAMES
        from myocollab.data.recording import Recording

        if not self._sig["emg"]:
            raise RuntimeError("no trial recorded yet; call reset() first")
        emg = np.concatenate(self._sig["emg"])
        fs = self.rig.timing.emg_fs_hz
        return Recording(
            t=np.arange(emg.shape[0]) / fs,
            emg=emg,
            fs_hz=fs,
            angles=np.concatenate(self._sig["angles"]),
            force=np.concatenate(self._sig["force"]),
            emg_names=MUSCLE_NAMES,
            angle_names=ANGLE_NAMES,
            force_names=FORCE_NAMES,
            meta={
                "participant": f"sim{self.participant_seed}",
                "session": f"task-trial seed {self._episode_seed}",
                "source": "simulated assembly trial",
                "protocol": "assembly_trial",
                "warmup_s": self.force_warmup_s,
                "force_path": self.force_path,
                "trial": self.trial_summary(),
                "rig": self.rig.to_dict(),
            },
        )

    def trial_record(self) -> TrialRecord:
        """Full per-cycle traces of the current (or just finished) episode."""
        lg = self._log

        def a(key: str, width: int | None) -> np.ndarray:
            if not lg[key]:
                return np.zeros((0, width)) if width else np.zeros(0)
            return np.asarray(lg[key], dtype=np.float64)

        s = self.trial_summary()
        return TrialRecord(
            t_s=a("t", None),
            force_true_n=a("ft", 3),
            force_obs_n=a("fo", 3),
            velocity_cmd_m_s=a("vc", 3),
            velocity_achieved_m_s=a("va", 3),
            position_m=a("p", 3),
            contact_force_n=a("fc", None),
            phase=list(lg["ph"]),
            reward=a("r", None),
            success=bool(s["success"]),
            safety_stop=bool(s["safety_stop"]),
            assembly_time_s=s["assembly_time_s"],
            assembly_error_mm=float(s["assembly_error_mm"]),
            peak_contact_force_n=float(s["peak_contact_force_n"]),
            meta={
                "participant_seed": self.participant_seed,
                "safety_reason": self._safety_reason,
                "force_path": self.force_path,
                "mode": self.mode,
                "operator": self.operator_params.to_dict(),
                "config": self.config.to_dict(),
                "rig": self.rig.to_dict(),
            },
        )

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """RGB frame (480, 640, 3) uint8 from the overview camera when ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.physics.model, height=480, width=640)
        self._renderer.update_scene(self.physics.data, camera="overview")
        return np.asarray(self._renderer.render())

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
