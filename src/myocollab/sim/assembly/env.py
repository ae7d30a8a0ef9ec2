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
from myocollab.jit import BufferViews, kernel
from myocollab.rig import Rig, RigParticipant, Timing
from myocollab.safety import SafetyRule, Stop
from myocollab.sim.assembly._draws import NormalDraws, draws_size, take_draw
from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.sim.assembly.operator import (
    PHASES,
    STAGES,
    OperatorParams,
    SimulatedOperator,
    assembly_operator_step,
)
from myocollab.sim.assembly.operator import REFILL as OPERATOR_REFILL
from myocollab.sim.assembly.physics import AssemblyPhysics
from myocollab.sim.assembly.task import TrialRecord, assembly_error_mm, error_xy_mm
from myocollab.skill.reward import ExpertReward, reward_state_step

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


# Layout of the environment's flat buffer (float64): observed force (and the previous step's),
# true force, the estimate before the safety check, the start pose, the command and the achieved
# velocity; then the values the step reads back in one go: peg-tip position, the reward's scalars
# (total, comfort, smoothness, penalty: axis means) and the Eq. 29 error; the per-axis reward, the
# reward kernel's (5, 3) output; constants (sensor noise, observation bound, what the world kernel
# does); the observation; the sensor noise's draws read ahead (``_draws``); the per-cycle log.
_F_OBS, _F_PREV, _F_TRUE, _EST, _START, _VC, _VA = 0, 3, 6, 9, 12, 15, 18
_POS, _R_TOTAL, _R_COMFORT, _R_SMOOTH, _R_PEN, _ERR, _R_AXES, _R_OUT = 21, 24, 25, 26, 27, 28, 29, 32
_NOISE, _LIMIT, _WHAT, _OBS = 47, 48, 49, 50
_DRAWS = _OBS + 12
_LOG = _DRAWS + draws_size()
# what the world kernel does (bits of st[_WHAT])
_DO_REWARD, _DO_OPERATOR, _DO_NOISE, _REWARD_ACHIEVED, _EXTRA_OBS = 1, 2, 4, 8, 16
# bits of the world kernel's code above the operator's: draws used up, refill them
_REFILL_OPERATOR, _REFILL_SENSOR = OPERATOR_REFILL, OPERATOR_REFILL << 1
# columns of the per-cycle log (TrialRecord): t, true force, observed force, command, achieved
# velocity, position, peak contact, reward
_L_T, _L_FT, _L_FO, _L_VC, _L_VA, _L_P, _L_FC, _L_R, _L_N = 0, 1, 4, 7, 10, 13, 16, 17, 18


@kernel
def _clip(x: float, limit: float) -> float:
    """``x`` clipped to +-``limit`` as ``ObsLayout.pack`` does (``np.maximum`` then ``np.minimum``; NaN stays)."""
    if x < -limit:
        x = -limit
    if x > limit:
        x = limit
    return x


@kernel
def _record_kernel(
    st: np.ndarray, finite: bool, qvel: np.ndarray, k: int, t_s: float, contact_n: float, reward: float
) -> None:  # pragma: no cover - compiled by numba (tested against the step-by-step path)
    """The observation's part of cycle ``k`` (1, 2, ...): the observed force (the estimate when
    ``finite``, else zero: ``CollabAssemblyEnv._observe``), its change since ``st[_F_PREV]``, the
    observation (6,) or, with ``_EXTRA_OBS``, (12,) with position and ``qvel`` (``ObsLayout.pack``)
    into ``st[_OBS:]``, the Eq. 29 error (``task.error_xy_mm``) into ``st[_ERR]`` and the cycle's log
    row. Calling it again (with ``finite`` False after a non-finite estimate) gives that call's result."""
    limit = st[_LIMIT]
    for i in range(3):
        f = st[_EST + i] if finite else 0.0
        df = f - st[_F_PREV + i]
        st[_F_OBS + i] = f
        st[_OBS + i] = _clip(f, limit)
        st[_OBS + 3 + i] = _clip(df, limit)
    if int(st[_WHAT]) & _EXTRA_OBS:
        for i in range(3):
            st[_OBS + 6 + i] = _clip(st[_POS + i], limit)
            st[_OBS + 9 + i] = _clip(qvel[i], limit)
    st[_ERR] = error_xy_mm(st[_POS] - 0.0, st[_POS + 1] - 0.0)
    r = _LOG + (k - 1) * _L_N
    st[r + _L_T] = t_s
    for i in range(3):
        st[r + _L_FT + i] = st[_F_TRUE + i]
        st[r + _L_FO + i] = st[_F_OBS + i]
        st[r + _L_VC + i] = st[_VC + i]
        st[r + _L_VA + i] = st[_VA + i]
        st[r + _L_P + i] = st[_POS + i]
    st[r + _L_FC] = contact_n
    st[r + _L_R] = reward


@kernel
def _world_kernel(
    st: np.ndarray, v_ach: np.ndarray, contact: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
    op_buf: np.ndarray, rw: np.ndarray, k: int, t_s: float, contact_n: float, reward: float,
) -> int:  # pragma: no cover - compiled by numba (tested against the step-by-step path)
    """The world's part of cycle ``k`` of :meth:`CollabAssemblyEnv.step` after the physics, on ``st``.

    Position ``start + qpos`` (``AssemblyPhysics.position_m``); the achieved velocity kept (the
    command is already in ``st[_VC]``); then by the bits of ``st[_WHAT]``: ``_DO_REWARD``, the
    expert reward (:func:`~myocollab.skill.reward.reward_state_step` on ``rw``) of the observed force
    and the command (the achieved velocity with ``_REWARD_ACHIEVED``) with its axis means
    (``RewardTerms.as_dict``); ``_DO_OPERATOR``, the operator's cycle
    (:func:`~myocollab.sim.assembly.operator.assembly_operator_step`) into the true force;
    ``_DO_NOISE``, the sensed force ``F_true + noise * draw`` and then :func:`_record_kernel` as for
    a finite estimate (the caller checks it and calls that again otherwise; ``reward`` is the
    log's reward without ``_DO_REWARD``). Returns the operator's code (0 without it) plus the
    ``_REFILL_*`` bits of draws used up.
    """
    what = int(st[_WHAT])
    for i in range(3):
        st[_F_PREV + i] = st[_F_OBS + i]
        st[_POS + i] = st[_START + i] + qpos[i]
        st[_VA + i] = v_ach[i]
    if what & _DO_REWARD:
        out = st[_R_OUT:_R_OUT + 15].reshape((5, 3))
        v = v_ach if what & _REWARD_ACHIEVED else st[_VC:_VC + 3]
        reward = reward_state_step(st[_F_OBS:_F_OBS + 3], v, rw, out)
        st[_R_TOTAL] = reward
        st[_R_COMFORT] = (out[0, 0] + out[0, 1] + out[0, 2]) / 3.0
        st[_R_SMOOTH] = (out[1, 0] + out[1, 1] + out[1, 2]) / 3.0
        st[_R_PEN] = (out[2, 0] + out[2, 1] + out[2, 2]) / 3.0
        for i in range(3):
            st[_R_AXES + i] = out[3, i]
    code = 0
    if what & _DO_OPERATOR:
        code = assembly_operator_step(op_buf, st[_POS:_POS + 3], qvel, contact, st[_F_TRUE:_F_TRUE + 3])
    if what & _DO_NOISE:
        d = take_draw(st, _DRAWS)
        noise = st[_NOISE]
        for i in range(3):
            st[_EST + i] = st[_F_TRUE + i] + noise * st[d + i]
        if st[_DRAWS] == st[_DRAWS + 1]:
            code |= _REFILL_SENSOR
        _record_kernel(st, True, qvel, k, t_s, contact_n, reward)
    return code


class CollabAssemblyEnv(BufferViews, gym.Env[np.ndarray, np.ndarray]):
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
        # the per-step state, observation, sensor draws and log in one buffer (one step = one
        # compiled call after the physics on the true path, see step())
        c = self.config  # frozen: its per-step numbers as attributes
        self._st = st = np.zeros(_LOG + c.max_cycles * _L_N)
        st[_START:_START + 3] = self.physics.start_position_m
        st[_NOISE], st[_LIMIT] = c.force_sensor_noise_n, float(self.obs_layout.limit)
        self._sensor_draws = NormalDraws(st, _DRAWS, self._sensor_rng)
        self._bind_views()
        self._cycle_s, self._success_m, self._max_cycles = c.control_cycle_s, c.success_depth_m, c.max_cycles
        self._noise_n, self._stop_on_estimate = c.force_sensor_noise_n, c.stop_on_estimated_force
        self._world_fn = _world_kernel.compiled()
        self._record_fn = _record_kernel.compiled()
        self._expert = type(self.reward_model) is ExpertReward  # fused into the world kernel
        self._null = type(self.reward_model) is NullReward
        self._fuse_operator = self._assembly = mode == "assembly"
        self._true_path = force_path == "true"
        self._custom_reward = not (self._expert or self._null)
        #: the whole step after the physics in one compiled call (no Python between the operator and the observation)
        self._compiled_path = self._fuse_operator and self._true_path and self._stream is None
        self._rw = np.zeros(1)
        self._op_buf = np.zeros(1)
        self._op_draws: NormalDraws | None = None
        self._init_episode_state()
        self._warm_kernels()

    # ------------------------------------------------------------------ helpers
    def _init_episode_state(self) -> None:
        self.safety_rule.reset()
        self._t = 0.0
        self._k = 0
        self._st[_F_OBS:_F_OBS + 3] = 0.0
        self._st[_F_TRUE:_F_TRUE + 3] = 0.0
        self._phase = "accel"
        self._done = False
        self._success = False
        self._safety = False
        self._safety_reason: str | None = None
        self._t_assembled: float | None = None
        self._peak = 0.0
        self._log_ph: list[str] = []
        what = _DO_REWARD if self._expert else 0
        if self._expert and self.reward_velocity == "achieved":
            what |= _REWARD_ACHIEVED
        if self.extra_obs:
            what |= _EXTRA_OBS
        if self._fuse_operator:
            what |= _DO_OPERATOR
            if self._true_path:
                what |= _DO_NOISE
            self._op_buf, self._op_draws = self.operator.fused_state()
        self._what = what
        self._st[_WHAT] = what
        if self._expert:
            self._rw = self.reward_model.kernel_state()  # type: ignore[attr-defined]

    def _bind_views(self) -> None:
        """The named views of ``self._st`` and of the physics' ``qpos``/``qvel`` (also after a copy)."""
        st = self._st
        self._f_obs = st[_F_OBS:_F_OBS + 3]  # views: written in place
        self._f_true = st[_F_TRUE:_F_TRUE + 3]
        self._est = st[_EST:_EST + 3]
        self._pos = st[_POS:_POS + 3]
        self._readback = st[_POS:_ERR + 1]  # position, reward scalars, error: one tolist()
        self._r_axes = st[_R_AXES:_R_AXES + 3]
        self._v_cmd = st[_VC:_VC + 3]  # the safety rule writes the command here
        self._obs_buf = st[_OBS:_OBS + self.obs_layout.size]
        self._logbuf = st[_LOG:].reshape(-1, _L_N)
        self._qpos, self._qvel = self.physics.data.qpos, self.physics.data.qvel  # views of MjData

    def _warm_kernels(self) -> None:
        """Compile (or load from numba's cache) the step's kernels for this environment's argument
        types now, on scratch copies, so that the first step carries no JIT cost."""
        st = self._st.copy()
        st[_WHAT] = 0
        z = np.zeros(3)
        self._world_fn(st, z, z, self._qpos.copy(), self._qvel.copy(), self._op_buf.copy(), self._rw.copy(), 1, 0.0, 0.0, 0.0)
        self._record_fn(st, True, self._qvel.copy(), 1, 0.0, 0.0, 0.0)

    def _stream_step(self, f_true: np.ndarray) -> Any:
        """The participant's arm for one cycle (EMG, angles, force sensor); the chunk is recorded."""
        hand = self.physics.position_m() + self._hand_offset
        chunk = self._stream.step(hand, f_true.copy(), self._n_emg)  # a copy: f_true may be a view of the state
        self._hand_in_reach = bool(getattr(chunk, "in_reach", True))
        if self.record_signals:
            self._sig["emg"].append(chunk.emg)
            self._sig["angles"].append(chunk.angles_deg)
            self._sig["force"].append(chunk.force_measured_n)
        return chunk

    def _estimate(self, chunk: Any) -> np.ndarray:
        """The force source's estimate for ``chunk`` (the last one when the EMG is stale)."""
        assert self.force_source is not None
        if self.safety_rule.check_fresh("emg", chunk.emg.shape[0] > 0):  # stale: keep the last estimate
            return self._f_obs.copy()
        return np.asarray(self.force_source.update(chunk.emg, chunk.angles_deg), dtype=np.float64).reshape(-1)[:3]

    def _sense(self, f_true: np.ndarray) -> np.ndarray:
        """The force the controller sees for the operator's true hand force."""
        chunk = self._stream_step(f_true) if self._stream is not None else None
        if self.force_path == "true":
            return f_true + self.config.force_sensor_noise_n * self._sensor_draws.next()
        return self._estimate(chunk)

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
        self._sensor_draws.start(self._sensor_rng)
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
        self._f_true[:] = out.force_n
        self._phase = out.phase
        if self._stream is not None:
            for _ in range(int(round(self.force_warmup_s / self.config.control_cycle_s))):
                self._sense(self._f_true)
        self._f_obs[:] = self._observe(self._sense(self._f_true), latch=False)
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
        """One control cycle (module docstring, steps 1-6).

        After the physics the world's arithmetic runs as one compiled call on the flat buffer
        ``self._st`` (:func:`_world_kernel`: position, expert reward, operator, sensor noise,
        observation, Eq. 29 error, the cycle's log row). What needs Python stays here: the safety
        rule, a replaced reward model, and off the true path in assembly mode the pre-training
        operator's draws, the participant's arm and the force source (the observation is then made
        by :func:`_record_kernel` after them, as it is again after a non-finite estimate).
        """
        if self._done:
            raise RuntimeError("step() called after the episode ended; call reset()")
        rule = self.safety_rule
        v_cmd = self._v_cmd
        flags = rule.command(action, v_cmd)
        phys = self.physics
        res = phys.step_cycle(v_cmd)
        k = self._k = self._k + 1
        t = self._t = k * self._cycle_s
        contact = res.contact_force_max_n
        if contact > self._peak:  # = max(self._peak, contact)
            self._peak = contact
        if rule.check_contact(contact):  # the safety rule holds in both modes
            self._safety = True
            self._safety_reason = "contact_force"
            phys.hold()
        v_ach = res.velocity_mean_m_s
        st = self._st
        reward = 0.0
        terms: Any = None
        if self._custom_reward:  # a replaced reward model: of the state the action responded to
            v_rew = v_cmd if self.reward_velocity == "commanded" else v_ach
            terms = self.reward_model.step(self._f_obs.copy(), v_rew.copy())
            reward = float(terms.total)
        code = self._world_fn(st, v_ach, res.contact_force_mean_n, self._qpos, self._qvel, self._op_buf, self._rw,
                              k, t, contact, reward)
        if code >= _REFILL_OPERATOR:
            if code & _REFILL_OPERATOR:
                self._op_draws.refill()  # type: ignore[union-attr]
            if code & _REFILL_SENSOR:
                self._sensor_draws.refill()
        px, py, pz, r_total, comfort, smooth, pen, err = self._readback.tolist()
        depth = phys.depth_at(px, py, pz)
        safety = self._safety
        if self._assembly and not safety and depth > self._success_m:
            self._success = True
            self._t_assembled = t
        success = self._success
        if self._fuse_operator:
            phase, stage = PHASES[code & 3], STAGES[(code >> 2) & 15]  # (the refill bits are above)
        else:  # pre-training: the operator draws for its strokes between the plan and the force
            out = self.operator.step(self._pos, phys.velocity_m_s(), phys.contact_force_vector_n())
            self._f_true[:] = out.force_n
            phase, stage = out.phase, out.stage
        if not self._compiled_path:
            if self._stream is not None:
                chunk = self._stream_step(self._f_true)
                if not self._true_path:
                    self._est[:] = self._estimate(chunk)
            if self._true_path and not self._what & _DO_NOISE:
                self._est[:] = self._f_true + self._noise_n * self._sensor_draws.next()
        finite = math.isfinite(rule.check_force(self._est, latch=self._stop_on_estimate and not safety and not success))
        if self._expert:
            reward = r_total
            reward_terms: dict[str, float] = {"comfort": comfort, "smoothness": smooth, "penalty": pen, "total": reward}
            reward_axes = self._r_axes.copy()
        elif terms is None:  # NullReward
            reward_terms, reward_axes = {}, np.zeros(3)
        else:
            reward_terms, reward_axes = terms.as_dict(), np.array(terms.total_axes, dtype=np.float64)
        if not (finite and self._what & _DO_NOISE):  # the world kernel made it with _DO_NOISE; else here, or again (zero force)
            self._record_fn(st, finite, self._qvel, k, t, contact, reward)
            err = st.item(_ERR)
        obs = self._obs_buf.copy()
        self._log_ph.append(phase)
        self._phase = phase
        if not safety and not success and rule.latched & _FORCE:
            # as the runtime safety layer does: an implausible force estimate stops the robot
            self._safety = safety = True
            self._safety_reason = "estimated_force"
            phys.hold()
        terminated = success or safety
        truncated = (not terminated) and k >= self._max_cycles
        self._done = terminated or truncated
        info: dict[str, Any] = {
            "reward_terms": reward_terms,
            "reward_axes": reward_axes,
            "true_force_n": self._f_true.copy(),
            "contact_force_n": contact,
            "velocity_cmd": v_cmd.copy(),
            "velocity_achieved": v_ach,
            "position_m": self._pos.copy(),
            "insertion_mm": 1e3 * depth,
            "error_mm": err,
            "phase": phase,
            "stage": stage,
            "success": success,
            "safety_stop": safety,
            "safety_reason": self._safety_reason,
            "action_nonfinite": flags & _NONFINITE_VELOCITY != 0,
            "action_clamped": flags & _CLAMPED != 0,
            "safety_flags": flags,
            "t_s": t,
            "hand_in_reach": self._hand_in_reach,
        }
        if self._done:
            info["trial"] = self.trial_summary()
        return obs, reward, terminated, truncated, info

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

        Raw EMG (n, C) mV (the participant's ``emg_names``: 6, or 8 for ``"myoarm+bra+trilat"``), joint angles (n, 4) deg and the force-sensor reading (n, 3) N at
        the rig's EMG rate (``meta["rig"]``), from the start of the warm-up (``meta["warmup_s"]``) to the last cycle. Needs
        ``record_signals=True``.
        """
        if not self.record_signals:
            raise RuntimeError("trial_recording() needs CollabAssemblyEnv(record_signals=True)")
        from myocollab.config import ANGLE_NAMES, FORCE_NAMES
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
            emg_names=self._participant.emg_names,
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
        lg = self._logbuf[: self._k]

        def a(col: int, width: int | None) -> np.ndarray:
            return lg[:, col].copy() if width is None else np.ascontiguousarray(lg[:, col : col + width])

        s = self.trial_summary()
        return TrialRecord(
            t_s=a(_L_T, None),
            force_true_n=a(_L_FT, 3),
            force_obs_n=a(_L_FO, 3),
            velocity_cmd_m_s=a(_L_VC, 3),
            velocity_achieved_m_s=a(_L_VA, 3),
            position_m=a(_L_P, 3),
            contact_force_n=a(_L_FC, None),
            phase=list(self._log_ph),
            reward=a(_L_R, None),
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
