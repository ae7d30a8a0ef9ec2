"""Training of the imitation actor-critic (paper section 4.4) and of the SAC baseline.

Two phases, at the environment's control cycle (50 ms):

1. **Pre-training** in the environment's ``mode="pretrain"``: the simulated operator moves
   the robot back and forth along X only (kinesthetic teaching). The policy commands X; Y and Z
   are commanded 0 and only X transitions are stored. ``pretrain_iters`` counts environment
   steps (one "iteration" = one control cycle = one stored transition and
   ``updates_per_step`` updates).
2. **Task training** in ``mode="assembly"`` for ``task_episodes`` episodes: the policy
   commands all three axes, each step stores three per-axis transitions with
   ``info["reward_axes"][d]``. An episode ends on success, on the 50 N safety stop (the
   environment terminates; the next episode starts from the initial position) or at the
   30 s time limit (truncation: bootstrapped).

Reward curves (Figure 12): per pre-training iteration the X-axis reward; per task episode
the mean per-step reward over the three axes (the same scale as the demonstration level of 2,
Eq. 18) and the episode's summed reward. Checkpoints (``agent.save`` + optimiser/RNG state +
replay as ``.npz``) are written after pre-training and every ``checkpoint_every`` episodes;
``resume=True`` continues from the last one (an interrupted episode is restarted).
"""

from __future__ import annotations

import contextlib
import json
import random
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from myocollab.atomic import atomic_path
from myocollab.atomic import write_json_atomic as _write_json_atomic
from myocollab.control.actor_critic import ACConfig, ImitationACController, ImitationActorCritic, check_world
from myocollab.control.baselines import SB3Controller, sac_obs_scale
from myocollab.control.demo_data import DemoSamples, preset_maxima
from myocollab.interfaces import OBS_LAYOUT, EnvFactory

CHECKPOINT_DIR = "checkpoint"
MODEL_DIR = "model"
CURVES_FILE = "curves.json"


@dataclass(frozen=True)
class TrainConfig:
    """Budget and bookkeeping of a training run.

    Attributes
    ----------
    pretrain_iters : int
        Pre-training environment steps (X only); 0 skips the phase.
    task_episodes : int
        Task-training episodes; 0 skips the phase.
    seed : int
        Seeds the learner and the environment resets (episode k uses ``seed + k``).
    checkpoint_every : int
        Task episodes between checkpoints.
    pretrain_axes : tuple of int
        Axes commanded and learned in pre-training (paper: X only).
    """

    pretrain_iters: int = 2000
    task_episodes: int = 40
    seed: int = 0
    checkpoint_every: int = 10
    pretrain_axes: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        if self.pretrain_iters < 0:
            raise ValueError(f"TrainConfig.pretrain_iters must be >= 0, got {self.pretrain_iters}")
        if self.task_episodes < 0:
            raise ValueError(f"TrainConfig.task_episodes must be >= 0, got {self.task_episodes}")
        if self.checkpoint_every < 1:
            raise ValueError(f"TrainConfig.checkpoint_every must be >= 1, got {self.checkpoint_every}")
        if not self.pretrain_axes or any(a not in (0, 1, 2) for a in self.pretrain_axes):
            raise ValueError(f"TrainConfig.pretrain_axes must be a non-empty subset of (0, 1, 2), got {self.pretrain_axes}")


@dataclass
class Curves:
    """Reward curves of a run (Figure 12)."""

    bc_loss: list[float] = field(default_factory=list)
    pretrain_reward: list[float] = field(default_factory=list)
    task_mean_reward: list[float] = field(default_factory=list)
    task_total_reward: list[float] = field(default_factory=list)
    task_success: list[bool] = field(default_factory=list)
    task_safety_stop: list[bool] = field(default_factory=list)
    task_steps: list[int] = field(default_factory=list)
    wall_s: dict[str, float] = field(default_factory=lambda: {"warm_start": 0.0, "pretrain": 0.0, "task": 0.0})


@dataclass
class TrainResult:
    """What :func:`train_imitation_ac` returns."""

    agent: ImitationActorCritic
    curves: Curves
    out_dir: Path | None

    def controller(self, name: str | None = None) -> ImitationACController:
        """The trained actor as a Controller."""
        default = "proposed" if self.agent.config.fuzzy_replay else "ablation"
        return ImitationACController(self.agent, name=name or default)


def ac_config_from_demos(samples: DemoSamples, fuzzy_replay: bool = True, **overrides: Any) -> ACConfig:
    """:class:`ACConfig` whose force scales / fuzzy maxima come from the demonstrations.

    ``force_max_n`` and ``dforce_max_n`` are the 95th percentiles of |F| and |dF| over all axes
    of the demonstrations resampled to the control cycle (:func:`preset_maxima`).
    """
    fmax, dfmax = preset_maxima(samples)
    return replace(ACConfig(force_max_n=fmax, dforce_max_n=dfmax, fuzzy_replay=fuzzy_replay), **overrides)


def _env_step(env: Any, v: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
    obs, reward, terminated, truncated, info = env.step(v.astype(np.float64))
    return np.asarray(obs, dtype=np.float64), float(reward), bool(terminated), bool(truncated), info


def _reward_axes(info: dict[str, Any]) -> np.ndarray:
    if "reward_axes" not in info:
        raise KeyError("environment info lacks 'reward_axes' (per-axis Eq. 18 rewards, shape (3,))")
    ra = np.asarray(info["reward_axes"], dtype=np.float64).reshape(-1)
    if ra.shape != (3,):
        raise ValueError(f"info['reward_axes'] must have shape (3,), got {ra.shape}")
    return ra


def train_imitation_ac(
    env_factory: EnvFactory,
    ac_config: ACConfig,
    train_config: TrainConfig,
    out_dir: str | Path | None = None,
    resume: bool = False,
    progress: Any | None = None,
    demos: DemoSamples | None = None,
) -> TrainResult:
    """Warm-start (behaviour cloning), pre-train (X only) and task-train the imitation actor-critic.

    Parameters
    ----------
    env_factory : callable
        ``env_factory("pretrain")`` / ``env_factory("assembly")`` -> Gymnasium env with the
        ``myocollab/CollabAssembly-v0`` contract (obs (6,) [F, dF] in N, action (3,) m/s,
        ``info["reward_axes"]`` (3,)).
    ac_config, train_config : ACConfig, TrainConfig
    out_dir : path, optional
        Where checkpoints, the final model (``model/``) and ``curves.json`` go.
    resume : bool
        Continue from ``out_dir/checkpoint`` when it exists (its config must equal ``ac_config``).
    progress : rich.progress.Progress, optional
        When given, two tasks (pre-training, task training) are added and advanced.
    demos : DemoSamples, optional
        The leader-follower demonstrations of the behaviour-cloning warm start; required when
        ``ac_config.bc_epochs > 0``.

    Returns
    -------
    TrainResult

    Raises
    ------
    ValueError
        A warm start without demonstrations, or an environment whose control cycle, speed
        limit or reward reading differs from ``ac_config``'s (both values named).
    """
    if (ac_config.bc_epochs > 0 or ac_config.bc_coef > 0) and demos is None:
        raise ValueError("ac_config.bc_epochs > 0 or bc_coef > 0 needs the demonstrations (demos=DemoSamples)")
    out = Path(out_dir) if out_dir is not None else None
    agent = ImitationActorCritic(ac_config, seed=train_config.seed)
    curves = Curves()
    start_iter, start_ep = 0, 0
    resumed = False
    if resume and out is not None and (out / CHECKPOINT_DIR / "progress.json").is_file():
        agent, curves, start_iter, start_ep = _load_checkpoint(out / CHECKPOINT_DIR, ac_config)
        resumed = True

    if ac_config.bc_coef > 0 and demos is not None:
        agent.set_demonstrations(*demos.pooled())
    # --------------------------------------------------------------- 0. warm start
    if ac_config.bc_epochs > 0 and not resumed and demos is not None:
        t0 = time.perf_counter()
        f, df, v = demos.pooled()
        curves.bc_loss = agent.behaviour_clone(f, df, v)
        curves.wall_s["warm_start"] = time.perf_counter() - t0

    vmax = ac_config.v_max_m_s
    # --------------------------------------------------------------- 1. pre-training
    if train_config.pretrain_iters > start_iter:
        axes = np.asarray(train_config.pretrain_axes)
        bar = progress.add_task("pre-training (X)", total=train_config.pretrain_iters, completed=start_iter) if progress else None
        env = env_factory("pretrain")
        _check_env_world(env, ac_config, agent)
        t0 = time.perf_counter()
        episode = 0
        obs, _ = env.reset(seed=train_config.seed + 100_000 + start_iter)
        obs = np.asarray(obs, dtype=np.float64)
        for it in range(start_iter, train_config.pretrain_iters):
            f, df = OBS_LAYOUT.split(obs)
            z, u_ax = agent.sample_action(agent.normalise(f[axes], df[axes]))
            u = np.zeros(3)
            u[axes] = u_ax
            obs2, _, term, trunc, info = _env_step(env, u * vmax)
            ra = _reward_axes(info)
            agent.store(f[axes], df[axes], z, ra[axes], OBS_LAYOUT.force(obs2)[axes], OBS_LAYOUT.dforce(obs2)[axes], term)
            if agent.ready():
                for _ in range(ac_config.updates_per_step):
                    agent.update()
            curves.pretrain_reward.append(float(ra[axes].mean()))
            obs = obs2
            if term or trunc:
                episode += 1
                obs, _ = env.reset(seed=train_config.seed + 100_000 + it + 1)
                obs = np.asarray(obs, dtype=np.float64)
            if progress is not None and bar is not None:
                progress.advance(bar)
        env.close()
        curves.wall_s["pretrain"] += time.perf_counter() - t0
        if out is not None:
            _save_checkpoint(out / CHECKPOINT_DIR, agent, curves, train_config.pretrain_iters, 0)
    start_iter = max(start_iter, train_config.pretrain_iters)

    # --------------------------------------------------------------- 2. task training
    if train_config.task_episodes > start_ep:
        bar = progress.add_task("task training", total=train_config.task_episodes, completed=start_ep) if progress else None
        env = env_factory("assembly")
        _check_env_world(env, ac_config, agent)
        t0 = time.perf_counter()
        for ep in range(start_ep, train_config.task_episodes):
            obs, _ = env.reset(seed=train_config.seed + ep)
            obs = np.asarray(obs, dtype=np.float64)
            total, steps, info = 0.0, 0, {}
            done = False
            while not done:  # bounded by the environment's time limit (truncation)
                f, df = OBS_LAYOUT.split(obs)
                z, u = agent.sample_action(agent.normalise(f, df))
                obs2, _, term, trunc, info = _env_step(env, u * vmax)
                ra = _reward_axes(info)
                agent.store(f, df, z, ra, *OBS_LAYOUT.split(obs2), term, success=bool(info.get("success", False)))
                if agent.ready():
                    for _ in range(ac_config.updates_per_step):
                        agent.update()
                total += float(ra.sum())
                steps += 1
                obs = obs2
                done = term or trunc
            curves.task_total_reward.append(total)
            curves.task_mean_reward.append(total / (3 * max(steps, 1)))
            curves.task_steps.append(steps)
            curves.task_success.append(bool(info.get("success", False)))
            curves.task_safety_stop.append(bool(info.get("safety_stop", False)))
            if progress is not None and bar is not None:
                progress.advance(bar)
            if out is not None and ((ep + 1) % train_config.checkpoint_every == 0):
                curves.wall_s["task"] += time.perf_counter() - t0
                t0 = time.perf_counter()
                _save_checkpoint(out / CHECKPOINT_DIR, agent, curves, start_iter, ep + 1)
        env.close()
        curves.wall_s["task"] += time.perf_counter() - t0

    if out is not None:
        _save_checkpoint(out / CHECKPOINT_DIR, agent, curves, start_iter, max(start_ep, train_config.task_episodes))
        agent.save(out / MODEL_DIR)
        write_json_atomic(out / CURVES_FILE, curves_to_json(curves, train_config))
    return TrainResult(agent, curves, out)


def _check_env_world(env: Any, ac_config: ACConfig, agent: ImitationActorCritic | None = None) -> None:
    """Refuse to train in an environment whose cycle, speed limit or reward reading differ from the config's.

    The environment's rig (``env.rig``) becomes ``agent.rig_``: the checkpoint stores the rig it was trained on.
    """
    base = getattr(env, "unwrapped", env)
    cfg = getattr(base, "config", None)
    if cfg is None or not hasattr(cfg, "control_cycle_s"):
        return  # a stand-in environment without a world description (tests)
    reward_model = getattr(base, "reward_model", None)
    check_world(
        ac_config, cycle_s=cfg.control_cycle_s, v_max_m_s=cfg.v_max_m_s,
        reward=getattr(reward_model, "reading", None), source="ACConfig",
    )
    rig = getattr(base, "rig", None)
    if agent is not None and rig is not None:
        agent.rig_ = rig


def curves_to_json(curves: Curves, train_config: TrainConfig | None = None) -> dict[str, Any]:
    """Serialisable curves (plus the train config) for ``curves.json`` and Figure 12."""
    d: dict[str, Any] = asdict(curves)
    d["demo_reward_level"] = 2.0
    if train_config is not None:
        d["train_config"] = asdict(train_config)
    return d


def write_json_atomic(path: Path, obj: Any) -> None:
    """JSON of training artefacts (NumPy scalars/arrays and paths allowed), written atomically."""
    _write_json_atomic(path, obj, sort_keys=False, default=_json_default)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.integer | np.floating | np.bool_):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON-serialisable: {type(o)}")


def _save_checkpoint(d: Path, agent: ImitationActorCritic, curves: Curves, iters_done: int, episodes_done: int) -> None:
    d.mkdir(parents=True, exist_ok=True)
    agent.save(d)
    with atomic_path(d / "training_state.pt") as tmp:
        torch.save(agent.training_state(), tmp)
    with atomic_path(d / "replay.npz") as tmp:
        np.savez(tmp, **agent.replay.state_dict())
    write_json_atomic(
        d / "progress.json",
        {
            "pretrain_iters_done": iters_done,
            "task_episodes_done": episodes_done,
            "curves": asdict(curves),
            "replay_rng": agent.rng.bit_generator.state,
        },
    )


def _load_checkpoint(d: Path, ac_config: ACConfig) -> tuple[ImitationActorCritic, Curves, int, int]:
    agent = ImitationActorCritic.load(d, expected_config=ac_config)
    agent.load_training_state(
        torch.load(d / "training_state.pt", map_location="cpu", weights_only=True),
        json.loads((d / "progress.json").read_text())["replay_rng"],
    )
    with np.load(d / "replay.npz", allow_pickle=False) as z:
        agent.replay.load_state_dict({k: z[k] for k in z.files})
    prog = json.loads((d / "progress.json").read_text())
    curves = Curves(**prog["curves"])
    return agent, curves, int(prog["pretrain_iters_done"]), int(prog["task_episodes_done"])


# ----------------------------------------------------------------------------- SAC
@contextlib.contextmanager
def _global_rng_guard() -> Iterator[None]:
    """stable-baselines3 seeds Python, NumPy and torch globally; restore them afterwards."""
    py_state, np_state = random.getstate(), np.random.get_state()  # noqa: NPY002 - restoring, not using
    with torch.random.fork_rng(devices=[]):
        try:
            yield
        finally:
            random.setstate(py_state)
            np.random.set_state(np_state)  # noqa: NPY002


def train_sac(
    env_factory: EnvFactory,
    force_max_n: float,
    dforce_max_n: float,
    total_steps: int = 3000,
    seed: int = 0,
    out_dir: str | Path | None = None,
    demos: DemoSamples | None = None,
    bc_epochs: int = 0,
) -> SB3Controller:
    """Train stable-baselines3 SAC on the assembly env (same reward, scalar) and wrap it.

    Observations are divided by the fuzzy preset maxima (:func:`sac_obs_scale`); actions are
    the env's ±0.02 m/s box (SB3 rescales them to [-1, 1] internally). Small network (64, 64).
    With ``demos`` and ``bc_epochs > 0`` the actor's deterministic action is first fitted to
    the demonstrated speeds (the same warm start as the actor-critic's, mirrored samples
    included). The model is saved as SB3's own zip (``sac.zip``) when ``out_dir`` is given.
    """
    import gymnasium as gym
    from stable_baselines3 import SAC

    if total_steps < 1:
        raise ValueError(f"total_steps must be >= 1, got {total_steps}")
    scale = sac_obs_scale(force_max_n, dforce_max_n)

    class _Scaled(gym.ObservationWrapper):  # type: ignore[type-arg]
        def __init__(self, env: Any) -> None:
            super().__init__(env)
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)

        def observation(self, observation: Any) -> Any:
            return (np.asarray(observation, dtype=np.float64) / scale).astype(np.float32)

    env = _Scaled(env_factory("assembly"))
    with _global_rng_guard():
        model = SAC(
            "MlpPolicy",
            env,
            learning_rate=1e-3,
            buffer_size=max(10_000, total_steps),
            learning_starts=min(200, total_steps // 2),
            batch_size=128,
            gamma=0.97,
            policy_kwargs={"net_arch": [64, 64]},
            seed=seed,
            device="cpu",
            verbose=0,
        )
        if demos is not None and bc_epochs > 0:
            _warm_start_sac(model, demos, scale, bc_epochs, seed)
        model.learn(total_timesteps=total_steps)
    env.close()
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        model.save(str(Path(out_dir) / "sac.zip"))
    return SB3Controller(model, scale, name="SAC")


def _warm_start_sac(model: Any, demos: DemoSamples, scale: np.ndarray, epochs: int, seed: int, batch_size: int = 256) -> list[float]:
    """Fit SAC's deterministic action ``tanh(mean)`` to the demonstrated speeds by least squares."""
    vmax = float(np.max(np.abs(model.action_space.high)))
    obs = np.concatenate([demos.force_n, demos.dforce_n], axis=1)
    act = np.clip(demos.velocity_m_s / vmax, -1.0, 1.0)
    obs, act = np.concatenate([obs, -obs]), np.concatenate([act, -act])  # mirrored, as for the actor-critic
    x = torch.as_tensor(obs / scale, dtype=torch.float32)
    y = torch.as_tensor(act, dtype=torch.float32)
    actor, opt = model.actor, model.actor.optimizer
    rng = np.random.default_rng(seed)
    losses = []
    for _ in range(int(epochs)):
        order = torch.as_tensor(rng.permutation(x.shape[0]))
        total = 0.0
        for i in range(0, x.shape[0], batch_size):
            idx = order[i : i + batch_size]
            loss = ((actor(x[idx], deterministic=True) - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * idx.shape[0]
        losses.append(total / x.shape[0])
    return losses


# ----------------------------------------------------------------------------- the assembly world
def assembly_env_factory(
    participant_seed: int = 0,
    criteria: Any = None,
    config: Any = None,
    force_source_factory: Callable[[], Any] | None = None,
    reward_reading: Any = None,
    participant_arm: str = "light",
    rig: Any = None,
) -> EnvFactory:
    """An :data:`EnvFactory` for ``myocollab.sim.assembly.env.CollabAssemblyEnv``.

    Parameters
    ----------
    participant_seed : int
        The simulated participant (operator habits, arm).
    criteria : SkillCriteria, optional
        Expert-reward criteria (default: the environment's default criteria).
    config : AssemblyConfig, optional
        The world.
    force_source_factory : callable, optional
        Returns a fresh :class:`myocollab.interfaces.ForceSource` per environment (the
        estimated-force path); ``None`` uses the true force plus sensor noise.
    reward_reading : RewardReading, optional
        The expert reward's reading (default: the paper reading).
    participant_arm : str
        Arm backend of the simulated participant on the estimated path (``"light"``, ``"myoarm"``).
    rig : myocollab.rig.Rig, optional
        The run's rig: the environment's timing, safety limits and participant (then
        ``participant_seed`` and ``participant_arm`` are not used; ``config`` must agree with it).
    """

    def make(mode: str) -> Any:
        from myocollab.sim.assembly.env import CollabAssemblyEnv

        fs = force_source_factory() if force_source_factory is not None else None
        who: dict[str, Any] = (
            {"rig": rig} if rig is not None else {"participant_seed": participant_seed, "participant_arm": participant_arm}
        )
        return CollabAssemblyEnv(
            force_source=fs,
            force_path="estimated" if fs is not None else "true",
            config=config,
            criteria=criteria,
            mode=mode,
            reward_reading=reward_reading,
            **who,
        )

    return make
