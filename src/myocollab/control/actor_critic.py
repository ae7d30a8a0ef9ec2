"""Imitation actor-critic with fuzzy partitioned replay (paper section 3.3, Eq. 19-21, 24-27).

Read top to bottom:

1. **State.** One policy is shared by the three axes. The per-axis state is
   ``S = [F_d / force_max_n, dF_d / dforce_max_n]`` (the preset maxima of the fuzzy
   memberships double as the normalisation scales; both are set from the demonstrations).
   Every environment step yields three per-axis transitions, each with its own per-axis
   reward ``info["reward_axes"][d]`` (Eq. 18).
2. **Actor (Eq. 19-20).** Two ReLU hidden layers, a linear mean ``mu`` and a softplus
   ``sigma`` (a floor of 0.01 for numerical safety only); ``z ~ N(mu, sigma)`` and the robot
   speed is ``v = v_max * squash(z)``, so C1 of Eq. 17 (|v| <= 0.02 m/s) holds by
   construction. ``squash="clip"`` is Eq. 20 as written; the default ``"tanh"`` keeps a
   restoring gradient for a mean past the limit (with a hard clip such a mean executes the
   same speed for every sample; observed in our first runs). The log-probability is taken
   at the stored ``z``.
3. **Critic (Eq. 21).** The critic takes ``[F_d, dF_d, v]``. Our reading: ``V(S)`` is the
   critic evaluated at the speed the current policy commands in ``S``,
   ``V(S) = C([S, squash(mu(S))])`` (``mu`` detached), i.e. the value of the policy's own
   speed in that force state. Feeding the executed sample instead would make it a Q function,
   whose TD error vanishes in expectation for every action and so gives the actor no signal.
4. **Advantage (Eq. 24-26).** ``A = r + gamma * V(S') - V(S)`` with ``gamma = 0.97``;
   bootstrapped after a time-limit truncation; ``V(S') = 0`` after a safety stop; after a
   successful assembly either 0 (literal) or the value of an absorbing state that keeps
   paying the demonstrations' level of 2 (``terminal_success="absorbing"``, the default:
   otherwise finishing ends a stream of positive rewards and timing out pays more).
5. **Update (Eq. 27).** A batch of ``T`` transitions from each sub-motion partition (``4T``;
   uniform ``4T`` for the no-fuzzy ablation). Critic: semi-gradient of ``0.5 * A^2``
   (the gradient ``A * grad V`` of Eq. 27, up to the constant); actor: ``-log pi(u|S) * A``
   with the raw TD advantage held fixed; both averaged over the batch, one Adam step each.
   Additions to the bare Eq. 27, each an :class:`ACConfig` switch that
   :meth:`ACConfig.paper_literal` turns off: a truncated importance weight ``min(1, pi/beta)``
   on replayed samples (samples from a much older policy otherwise dominate the gradient
   through ``(z - mu)^2 / sigma^3`` and collapse sigma), a small entropy bonus of the
   *squashed* policy (the Gaussian's entropy does not see a saturated mean), and mirrored
   transitions ``(F, dF, z) -> (-F, -dF, -z)`` (the per-axis reward is invariant under it; the
   pre-training operator otherwise pushes one way for a whole stroke and the policy learns
   "move +" for every force).
6. **Imitation.** Before pre-training, the actor's mean is fitted by least squares to the
   follower's speed in the leader-follower demonstrations (:meth:`behaviour_clone`), and a
   behaviour-cloning term stays in the actor loss while the expert reward trains it
   (``bc_coef``): our reading of "imitation reinforcement learning" (``bc_epochs = bc_coef = 0``
   is the no-imitation ablation).

Shapes: every per-sample tensor is 1-D ``(B,)``; network heads are squeezed from ``(B, 1)``
before they meet the rewards (an ``(B, 1) - (B,)`` difference would silently broadcast to
``(B, B)``; tests check this).

Saving: ``model.pt`` holds the ``state_dict`` (loaded with ``weights_only=True``) and
``config.json`` the :class:`ACConfig` and the :class:`~myocollab.rig.Rig` it was trained on
(``"rig"``); a checkpoint made with another config, or (given the run's rig) for another control
cycle or other safety limits, refuses to load. Build the config of a run with
:meth:`ACConfig.for_rig` so its cycle and speed limit are the rig's.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from myocollab.atomic import atomic_path, write_text_atomic
from myocollab.config import CONTROL_CYCLE_S, PHYSICS_STEP_S, V_MAX_M_S, SafetyLimits
from myocollab.control.fuzzy import FuzzySubMotionClassifier, SubMotion
from myocollab.control.replay import Batch, PartitionedReplay, ReplayBuffer
from myocollab.jit import kernel
from myocollab.rig import Rig, RigMismatch, Timing, stored_rig
from myocollab.safety import sanitize_velocity
from myocollab.skill.reward import PAPER_READING, RewardReading

log = logging.getLogger(__name__)

#: File names inside a controller checkpoint directory.
MODEL_FILE = "model.pt"
CONFIG_FILE = "config.json"
#: ``kind`` written into ``config.json``.
CHECKPOINT_KIND = "myocollab.ImitationAC"
#: The per-axis state of Eq. 19, in order.
STATE_LAYOUT = "F,dF"
#: The fields a checkpoint must share with the world it runs in (refused otherwise).
WORLD_FIELDS: tuple[str, ...] = ("cycle_s", "v_max_m_s", "state_layout", "reward")
#: The rig fields a checkpoint must share with the run that uses it: the cycle (``dforce`` is per
#: cycle) and the safety limits (trained under the rule it runs under).
CONTROLLER_RIG_FIELDS: tuple[str, ...] = ("timing.control_cycle_s", "limits")


@dataclass(frozen=True)
class ACConfig:
    """Hyperparameters of the imitation actor-critic.

    Attributes
    ----------
    force_max_n : float
        Preset maximum operator force, N: the ``b`` of the force memberships (Eq. 22) and the
        force normalisation scale. Set from the demonstrations (95th percentile of |F|).
    dforce_max_n : float
        Preset maximum force change per control cycle, N (same role for dF).
    hidden_units : int
        Width of each of the two hidden layers of actor and critic.
    gamma : float
        Discount factor (paper: 0.97).
    actor_lr, critic_lr : float
        Adam learning rates.
    batch_per_partition : int
        T of Eq. 27: samples drawn from each partition per update.
    buffer_capacity : int
        Capacity of each replay partition (of the single buffer for the ablation: 4x).
    learning_starts : int
        Stored per-axis transitions before the first update.
    updates_per_step : int
        Gradient updates per environment step.
    init_sigma : float
        Initial policy standard deviation in normalised action units (1 = v_max).
        Paper: Eq. 19's softplus sigma, initial value unstated.
    sigma_min, sigma_max : float
        Bounds of sigma, normalised units. Paper: no floor. We keep a small floor (0.01 =
        0.2 mm/s) for numerical safety only; our first implementation's floor of 0.3 flipped
        the sign of small commands ~15 % of the time and made any proportional response score
        worse than sign(F) under the C2 penalty (``docs/control.md``).
    grad_clip : float
        Global gradient-norm clip per network (<= 0 disables).
    normalize_advantage : bool
        Standardise the advantages of a batch before the actor step (the critic still
        regresses the raw TD error). Paper: raw TD error (Eq. 26-27), our default; standardised
        advantages with actor_lr 1e-3 collapsed several runs into a constant +-20 mm/s.
    entropy_coef : float
        Weight of the policy-entropy bonus in the actor loss (0 = the paper's bare Eq. 27).
    squash : {"tanh", "clip"}
        How the sampled ``z`` becomes a speed within C1 (|v| <= v_max). ``"clip"``: Eq. 20 as
        written, ``v = clip(z)``; ``"tanh"``: ``v = v_max tanh(z)`` (a mean past the limit
        still gets a restoring gradient).
    entropy_of_squashed : bool
        Take the entropy bonus of the distribution of the executed (squashed) speed,
        ``H(z) + E[log(1 - tanh(z)^2)]`` estimated with one reparameterised sample, rather than
        of the Gaussian before the squash. The Gaussian entropy does not see saturation, so
        nothing discouraged a mean parked at +-v_max; the squashed one falls as the mean
        saturates. Only used with ``squash="tanh"``.
    ratio_max : float
        Truncation of the importance weight ``min(ratio_max, pi(z|S) / beta(z|S))`` applied to
        each replayed sample's policy-gradient term (0 disables = the bare Eq. 27).
    mirror_augment : bool
        Also store every per-axis transition mirrored, ``(F, dF, z) -> (-F, -dF, -z)`` with the
        same reward. Eq. 18 per axis depends on F and v only through ``|F * dx|``,
        ``sign(F * dx)``, ``|dV|`` and ``|dF|``, so it is invariant under that reflection;
        the paper makes the same kind of assumption when it pre-trains one axis for all three.
    fuzzy_replay : bool
        Partition replay by sub-motion (False = the paper's ablation model).
    bc_epochs : int
        Behaviour-cloning warm start of the actor's mean from the leader-follower
        demonstrations before pre-training (0 = none, the paper-literal learner). Our reading
        of "imitation": the same demonstrations that give F_imt, V_imt, P_imt also give the
        follower's force-to-speed response, fitted by least squares in speed.
    bc_lr : float
        Adam learning rate of the warm start.
    bc_coef : float
        Weight of a behaviour-cloning term kept in the actor loss during pre-training and task
        training, ``bc_coef * mean((squash(mu(S_demo)) - v_demo / v_max)^2)`` over a mini-batch
        of the demonstrations per update (0 = the bare Eq. 27). Keeps the policy near the
        demonstrated response while the expert reward improves it (imitation and RL at once,
        as in demonstration-augmented policy gradients); needs :meth:`set_demonstrations`.
    terminal_success : {"absorbing", "zero"}
        Value of the state after a successful assembly. ``"zero"`` (Eq. 26 with V = 0 after a
        termination, the literal reading) makes a success end a stream of positive rewards, so
        a timed-out episode collects more return than a finished one. ``"absorbing"``: the
        assembled state is absorbing and keeps paying ``absorbing_reward`` per cycle, i.e. the
        successful transition bootstraps ``absorbing_reward / (1 - gamma)``. A safety stop
        stays at zero.
    absorbing_reward : float
        Per-cycle reward of the absorbing assembled state: 2, the demonstrations' level
        (R_F = R_V = 1, "the reward value of the expert demonstration is 2").
    v_max_m_s : float
        Per-axis speed limit, m/s.
    cycle_s : float
        Control cycle the controller was trained at, s (``dforce_max_n`` is per cycle).
    reward : RewardReading
        The expert-reward reading the learner was trained with.
    state_layout : str
        Names of the per-axis state features, in order (``"F,dF"``: Eq. 19's ``[F_d, dF_d]``).
    state_clip : float
        Normalised states are clipped to +-state_clip.
    """

    force_max_n: float = 10.0
    dforce_max_n: float = 1.0
    hidden_units: int = 64
    gamma: float = 0.97
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    batch_per_partition: int = 32
    buffer_capacity: int = 50_000
    learning_starts: int = 256
    updates_per_step: int = 1
    init_sigma: float = 0.05
    sigma_min: float = 0.01
    sigma_max: float = 1.0
    grad_clip: float = 1.0
    normalize_advantage: bool = False
    entropy_coef: float = 1e-3
    squash: str = "tanh"
    entropy_of_squashed: bool = True
    ratio_max: float = 1.0
    mirror_augment: bool = True
    fuzzy_replay: bool = True
    bc_epochs: int = 30
    bc_lr: float = 1e-3
    bc_coef: float = 100.0
    terminal_success: str = "absorbing"
    absorbing_reward: float = 2.0
    v_max_m_s: float = V_MAX_M_S
    cycle_s: float = CONTROL_CYCLE_S
    reward: RewardReading = PAPER_READING
    state_layout: str = STATE_LAYOUT
    state_clip: float = 5.0

    def __post_init__(self) -> None:
        positive = ("force_max_n", "dforce_max_n", "actor_lr", "critic_lr", "init_sigma", "sigma_min", "v_max_m_s",
                    "state_clip", "bc_lr", "cycle_s")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"ACConfig.{name} must be a finite number > 0, got {value}")
        for name in ("hidden_units", "batch_per_partition", "buffer_capacity", "updates_per_step"):
            if getattr(self, name) < 1:
                raise ValueError(f"ACConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.ratio_max < 0:
            raise ValueError(f"ACConfig.ratio_max must be >= 0, got {self.ratio_max}")
        if self.entropy_coef < 0:
            raise ValueError(f"ACConfig.entropy_coef must be >= 0, got {self.entropy_coef}")
        if self.bc_epochs < 0:
            raise ValueError(f"ACConfig.bc_epochs must be >= 0, got {self.bc_epochs}")
        if not (math.isfinite(self.bc_coef) and self.bc_coef >= 0):
            raise ValueError(f"ACConfig.bc_coef must be finite and >= 0, got {self.bc_coef}")
        if self.squash not in ("tanh", "clip"):
            raise ValueError(f"ACConfig.squash must be 'tanh' or 'clip', got {self.squash!r}")
        if self.terminal_success not in ("absorbing", "zero"):
            raise ValueError(f"ACConfig.terminal_success must be 'absorbing' or 'zero', got {self.terminal_success!r}")
        if not math.isfinite(self.absorbing_reward):
            raise ValueError(f"ACConfig.absorbing_reward must be finite, got {self.absorbing_reward}")
        if not isinstance(self.reward, RewardReading):
            raise TypeError(f"ACConfig.reward must be a RewardReading, got {type(self.reward).__name__}")
        if self.state_layout != STATE_LAYOUT:
            raise ValueError(f"ACConfig.state_layout must be {STATE_LAYOUT!r}, got {self.state_layout!r}")
        if self.learning_starts < 0:
            raise ValueError(f"ACConfig.learning_starts must be >= 0, got {self.learning_starts}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"ACConfig.gamma must be in [0, 1), got {self.gamma}")
        if not self.sigma_min < self.init_sigma <= self.sigma_max:
            raise ValueError(
                f"ACConfig needs sigma_min < init_sigma <= sigma_max, got "
                f"{self.sigma_min}, {self.init_sigma}, {self.sigma_max}"
            )

    @property
    def batch_size(self) -> int:
        """Samples per update: 4T (Eq. 27)."""
        return len(SubMotion) * self.batch_per_partition

    def to_json(self) -> dict[str, Any]:
        """Plain dict for ``config.json``."""
        d = asdict(self)
        d["reward"] = self.reward.to_json()
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> ACConfig:
        """Inverse of :meth:`to_json`; unknown keys are an error naming them."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown ACConfig field(s) {unknown}")
        d = dict(d)
        if isinstance(d.get("reward"), dict):
            d["reward"] = RewardReading.from_json(d["reward"])
        return cls(**d)

    @classmethod
    def for_rig(cls, rig: Rig, **hyperparameters: Any) -> ACConfig:
        """The config of a run on ``rig``: its control cycle and velocity limit, other fields as given."""
        clash = sorted({"cycle_s", "v_max_m_s"} & set(hyperparameters))
        if clash:
            raise ValueError(f"ACConfig.for_rig: {clash} come from the rig")
        return cls(cycle_s=rig.timing.control_cycle_s, v_max_m_s=rig.limits.v_max_m_s, **hyperparameters)

    def rig(self, base: Rig | None = None) -> Rig:
        """``base`` (default ``Rig()``) with this config's cycle and velocity limit (old checkpoints' rig)."""
        b = base if base is not None else Rig()
        physics = b.timing.physics_step_s if Timing.nests(self.cycle_s, b.timing.physics_step_s) else (
            PHYSICS_STEP_S if Timing.nests(self.cycle_s, PHYSICS_STEP_S) else self.cycle_s)
        t = b.timing
        timing = Timing(t.emg_fs_hz, t.angle_fs_hz, t.model_rate_hz, self.cycle_s, physics)
        lim = SafetyLimits(self.v_max_m_s, b.limits.f_stop_n, b.limits.watchdog_cycles)
        return Rig(timing, lim, b.participant)

    @classmethod
    def paper_literal(cls, **overrides: Any) -> ACConfig:
        """The learner exactly as Eq. 19-27 write it, in our best literal reading.

        Gaussian speed clipped to C1 (Eq. 20), learned softplus sigma with no floor to speak
        of, raw TD advantages, no entropy bonus, no importance weights, no mirrored samples,
        no behaviour cloning (neither the warm start nor the term in the actor loss), V = 0 after
        any termination. Learning rates, widths
        and the initial sigma, which the paper does not give, are ours.
        """
        base = {
            "squash": "clip", "sigma_min": 1e-3, "entropy_coef": 0.0, "entropy_of_squashed": False,
            "ratio_max": 0.0, "mirror_augment": False, "normalize_advantage": False, "bc_epochs": 0,
            "bc_coef": 0.0, "terminal_success": "zero",
        }
        return cls(**{**base, **overrides})

    def mismatch(self, other: ACConfig, names: tuple[str, ...] | None = None) -> dict[str, tuple[Any, Any]]:
        """Fields (all, or ``names``) whose values differ: ``{name: (self's, other's)}``."""
        keys = names if names is not None else tuple(f.name for f in fields(ACConfig))
        return {k: (getattr(self, k), getattr(other, k)) for k in keys if getattr(self, k) != getattr(other, k)}


def squash_np(z: np.ndarray, mode: str) -> np.ndarray:
    """Normalised speed ``u`` in [-1, 1] of the pre-squash action ``z``: ``tanh(z)`` or ``clip(z, -1, 1)``."""
    return np.tanh(z) if mode == "tanh" else np.clip(z, -1.0, 1.0)


def squash_torch(z: torch.Tensor, mode: str) -> torch.Tensor:
    """:func:`squash_np` for tensors."""
    return torch.tanh(z) if mode == "tanh" else z.clamp(-1.0, 1.0)


def log1m_tanh_sq(z: torch.Tensor) -> torch.Tensor:
    """``log(1 - tanh(z)^2)`` without cancellation: ``2 (log 2 - z - softplus(-2 z))``."""
    return 2.0 * (math.log(2.0) - z - nn.functional.softplus(-2.0 * z))


class Actor(nn.Module):
    """Eq. 19: two ReLU layers, a linear mean and a softplus standard deviation.

    Both are in the pre-squash action space ``z``; the speed is ``v_max * tanh(z)``.
    """

    def __init__(self, hidden: int, init_sigma: float, sigma_min: float, sigma_max: float) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Linear(2, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.mu = nn.Linear(hidden, 1)
        self.sigma = nn.Linear(hidden, 1)
        self.sigma_min, self.sigma_max = sigma_min, sigma_max
        nn.init.zeros_(self.mu.bias)
        nn.init.uniform_(self.mu.weight, -1e-3, 1e-3)  # start near zero speed
        nn.init.zeros_(self.sigma.weight)
        # softplus(bias) + sigma_min = init_sigma
        target = init_sigma - sigma_min
        nn.init.constant_(self.sigma.bias, math.log(math.expm1(target)))

    def forward(self, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``s`` (B, 2) -> ``mu`` (B,), ``sigma`` (B,)."""
        h = self.body(s)
        mu = self.mu(h).squeeze(-1)
        sigma = (nn.functional.softplus(self.sigma(h)).squeeze(-1) + self.sigma_min).clamp(max=self.sigma_max)
        return mu, sigma


class Critic(nn.Module):
    """Eq. 21: value of a normalised speed ``u`` in the normalised state ``s``."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(3, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1)
        )

    def forward(self, s: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``s`` (B, 2), ``u`` (B,) -> value (B,)."""
        return self.net(torch.cat([s, u.reshape(-1, 1)], dim=1)).squeeze(-1)


def td_advantage(
    reward: torch.Tensor, value: torch.Tensor, next_value: torch.Tensor, terminal: torch.Tensor, gamma: float
) -> torch.Tensor:
    """Eq. 26: ``A = r + gamma * V(S') * (1 - terminal) - V(S)``; all inputs (B,), output (B,).

    Raises ``ValueError`` unless every input is 1-D of the same length (guards the (B, 1)
    versus (B,) broadcasting trap).
    """
    shapes = {t.shape for t in (reward, value, next_value, terminal)}
    if len(shapes) != 1 or len(next(iter(shapes))) != 1:
        raise ValueError(f"td_advantage needs 1-D inputs of one length, got shapes {[tuple(s) for s in shapes]}")
    return reward + gamma * next_value * (1.0 - terminal.to(reward.dtype)) - value


class ImitationActorCritic:
    """The learner: networks, optimisers, replay, fuzzy classifier and the Eq. 27 update.

    Parameters
    ----------
    config : ACConfig
        Hyperparameters.
    seed : int
        Seeds network initialisation (without touching the global torch RNG for longer than
        the construction), action sampling (own ``torch.Generator``) and replay sampling.
    """

    def __init__(self, config: ACConfig, seed: int = 0) -> None:
        self.config = config
        self.seed = int(seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            self.actor = Actor(config.hidden_units, config.init_sigma, config.sigma_min, config.sigma_max).double()
            self.critic = Critic(config.hidden_units).double()
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr)
        self.torch_gen = torch.Generator().manual_seed(self.seed + 1)
        self.rng = np.random.default_rng(self.seed + 2)
        self.classifier = FuzzySubMotionClassifier(config.force_max_n, config.dforce_max_n)
        self.replay: PartitionedReplay | ReplayBuffer
        if config.fuzzy_replay:
            self.replay = PartitionedReplay(config.buffer_capacity, 2, self.rng)
        else:
            self.replay = ReplayBuffer(len(SubMotion) * config.buffer_capacity, 2, self.rng)
        self.n_updates_ = 0
        self.nonfinite_actions_ = 0
        self._demo_s: torch.Tensor | None = None
        self._demo_u: torch.Tensor | None = None

    # ----------------------------------------------------------------- state and policy
    def normalise(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Per-axis states ``[F/force_max, dF/dforce_max]``, shape (n, 2), clipped to +-state_clip."""
        f = np.asarray(force_n, dtype=np.float64).reshape(-1) / self.config.force_max_n
        df = np.asarray(dforce_n, dtype=np.float64).reshape(-1) / self.config.dforce_max_n
        c = self.config.state_clip
        return np.clip(np.stack([f, df], axis=1), -c, c)

    def policy(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``mu`` and ``sigma`` of the pre-squash action ``z``, each shape (n,)."""
        with torch.no_grad():
            mu, sigma = self.actor(torch.as_tensor(states, dtype=torch.float64))
        return mu.numpy().copy(), sigma.numpy().copy()

    def sample_action(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exploratory actions (Eq. 20): ``z ~ N(mu, sigma)`` and the normalised speed ``u = squash(z)``.

        Returns ``(z, u)``, each shape (n,); store ``z`` (the log-probability is taken there),
        command ``u * v_max``. A non-finite policy output gives ``z = u = 0`` (no motion) and
        is counted in ``nonfinite_actions_``.
        """
        with torch.no_grad():
            mu, sigma = self.actor(torch.as_tensor(states, dtype=torch.float64))
            noise = torch.randn(mu.shape, generator=self.torch_gen, dtype=torch.float64)
            z = (mu + sigma * noise).numpy().copy()
        z = self._finite(z)
        return z, squash_np(z, self.config.squash)

    def mean_action(self, states: np.ndarray) -> np.ndarray:
        """Deterministic normalised speed ``squash(mu)``, shape (n,), in [-1, 1]."""
        mu, _ = self.policy(states)
        return squash_np(self._finite(mu), self.config.squash)

    def _finite(self, z: np.ndarray) -> np.ndarray:
        bad = ~np.isfinite(z)
        if bad.any():
            self.nonfinite_actions_ += int(bad.sum())
            log.warning("actor produced a non-finite action for %d axis/axes; commanding zero speed", int(bad.sum()))
            z = np.where(bad, 0.0, z)
        return z

    # ------------------------------------------------------------------------- replay
    def store(
        self,
        force_n: np.ndarray,
        dforce_n: np.ndarray,
        action_z: np.ndarray,
        reward: np.ndarray,
        next_force_n: np.ndarray,
        next_dforce_n: np.ndarray,
        terminal: bool,
        success: bool = False,
    ) -> np.ndarray:
        """Store the per-axis transitions of one step; returns their sub-motions, shape (n,).

        Parameters
        ----------
        force_n, dforce_n : ndarray, shape (n,), N
            F_d[t], dF_d[t] of the axes used (n = 3 in the task, 1 in X-only pre-training).
        action_z : ndarray, shape (n,)
            The sampled pre-squash action ``z`` (from :meth:`sample_action`).
        reward : ndarray, shape (n,)
            Per-axis reward r_d[t].
        next_force_n, next_dforce_n : ndarray, shape (n,), N
            The state at t + 1.
        terminal : bool
            The episode terminated at t + 1 (no bootstrap from the critic).
        success : bool
            The termination is a successful assembly. With ``terminal_success="absorbing"``
            the stored reward gains the absorbing state's value,
            ``gamma * absorbing_reward / (1 - gamma)`` (:meth:`terminal_value`).
        """
        f = np.asarray(force_n, dtype=np.float64).reshape(-1)
        df = np.asarray(dforce_n, dtype=np.float64).reshape(-1)
        f2 = np.asarray(next_force_n, dtype=np.float64).reshape(-1)
        df2 = np.asarray(next_dforce_n, dtype=np.float64).reshape(-1)
        n = f.shape[0]
        a = np.asarray(action_z, dtype=np.float64).reshape(-1)
        r = np.asarray(reward, dtype=np.float64).reshape(-1)
        if a.shape[0] != n or r.shape[0] != n:
            raise ValueError(f"store: {n} axes of state but {a.shape[0]} actions and {r.shape[0]} rewards")
        if terminal and success:
            r = r + self.config.gamma * self.terminal_value()
        part_own = self.classifier.classify(f, df)
        if self.config.mirror_augment:  # (F, dF, v) -> (-F, -dF, -v) leaves Eq. 18 unchanged
            f, df, f2, df2 = np.concatenate([f, -f]), np.concatenate([df, -df]), np.concatenate([f2, -f2]), np.concatenate([df2, -df2])
            a, r = np.concatenate([a, -a]), np.concatenate([r, r])
        s = self.normalise(f, df)
        s2 = self.normalise(f2, df2)
        part = self.classifier.classify(f, df)
        term = np.full(f.shape[0], bool(terminal))
        with torch.no_grad():  # behaviour log-density: the actor has not changed since sampling
            mu, sigma = self.actor(torch.as_tensor(s, dtype=torch.float64))
            logp_b = torch.distributions.Normal(mu, sigma).log_prob(torch.as_tensor(a)).numpy()
        if isinstance(self.replay, PartitionedReplay):
            self.replay.add(s, a, r, s2, term, part, logp_b)
        else:
            self.replay.add(s, a, r, s2, term, logp_b)
        return part_own

    def terminal_value(self) -> float:
        """Value of the state after a successful assembly: ``absorbing_reward / (1 - gamma)`` or 0."""
        cfg = self.config
        return cfg.absorbing_reward / (1.0 - cfg.gamma) if cfg.terminal_success == "absorbing" else 0.0

    def ready(self) -> bool:
        """Enough transitions stored to start updating."""
        return len(self.replay) >= max(1, self.config.learning_starts)

    # ------------------------------------------------------------------------- update
    def update(self, batch: Batch | None = None) -> dict[str, float]:
        """One Eq. 27 update from a fresh batch (or the one given); returns losses and stats."""
        cfg = self.config
        if batch is None:
            batch = self.replay.sample_batch(cfg.batch_per_partition)
        s = torch.as_tensor(batch.state, dtype=torch.float64)
        z = torch.as_tensor(batch.action, dtype=torch.float64)
        r = torch.as_tensor(batch.reward, dtype=torch.float64)
        s2 = torch.as_tensor(batch.next_state, dtype=torch.float64)
        term = torch.as_tensor(batch.terminal, dtype=torch.float64)

        sq = cfg.squash
        with torch.no_grad():
            mu_s, _ = self.actor(s)
            mu_s2, _ = self.actor(s2)
            next_value = self.critic(s2, squash_torch(mu_s2, sq))
        value = self.critic(s, squash_torch(mu_s, sq))  # V(S): the critic at the policy's own speed
        advantage = td_advantage(r, value, next_value, term, cfg.gamma)  # (B,)
        critic_loss = 0.5 * (advantage**2).mean()
        self.critic_opt.zero_grad()
        critic_loss.backward()
        if cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.grad_clip)
        self.critic_opt.step()

        mu, sigma = self.actor(s)
        dist = torch.distributions.Normal(mu, sigma)
        logp = dist.log_prob(z)  # (B,); the tanh Jacobian depends on z only, not on the weights
        adv = advantage.detach()
        if cfg.normalize_advantage and adv.shape[0] > 1:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        if cfg.ratio_max > 0:  # truncated importance weight of the replayed (older-policy) sample
            logp_b = torch.as_tensor(batch.behaviour_logp, dtype=torch.float64)
            weight = torch.exp(logp.detach() - logp_b).clamp(max=cfg.ratio_max)
        else:
            weight = torch.ones_like(logp)
        actor_loss = -(weight * logp * adv).mean()
        if cfg.bc_coef > 0 and self._demo_s is not None and self._demo_u is not None:
            idx = torch.as_tensor(self.rng.integers(0, self._demo_s.shape[0], size=cfg.batch_size))
            mu_d, _ = self.actor(self._demo_s[idx])
            actor_loss = actor_loss + cfg.bc_coef * ((squash_torch(mu_d, cfg.squash) - self._demo_u[idx]) ** 2).mean()
        if cfg.entropy_coef > 0:
            actor_loss = actor_loss - cfg.entropy_coef * self._entropy(mu, sigma, dist).mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        if cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.grad_clip)
        self.actor_opt.step()
        self.n_updates_ += 1
        return {
            "critic_loss": float(critic_loss.detach()),
            "actor_loss": float(actor_loss.detach()),
            "advantage_mean": float(advantage.detach().mean()),
            "sigma_mean": float(sigma.detach().mean()),
        }

    def _entropy(self, mu: torch.Tensor, sigma: torch.Tensor, dist: torch.distributions.Normal) -> torch.Tensor:
        """Per-sample entropy of the policy: of the executed speed (squashed) or of the Gaussian."""
        h = dist.entropy()
        if self.config.squash == "tanh" and self.config.entropy_of_squashed:
            eps = torch.randn(mu.shape, generator=self.torch_gen, dtype=mu.dtype)
            h = h + log1m_tanh_sq(mu + sigma * eps)  # one reparameterised sample of E[log |du/dz|]
        return h

    # ------------------------------------------------------------------ warm start
    def set_demonstrations(self, force_n: np.ndarray, dforce_n: np.ndarray, velocity_m_s: np.ndarray) -> None:
        """Keep per-axis demonstration samples for the ``bc_coef`` term (mirrored when ``mirror_augment``)."""
        s, u = self._demo_tensors(force_n, dforce_n, velocity_m_s)
        self._demo_s, self._demo_u = s, u

    def _demo_tensors(
        self, force_n: np.ndarray, dforce_n: np.ndarray, velocity_m_s: np.ndarray
    ) -> tuple[torch.Tensor, torch.Tensor]:
        cfg = self.config
        f = np.asarray(force_n, dtype=np.float64).reshape(-1)
        df = np.asarray(dforce_n, dtype=np.float64).reshape(-1)
        u = np.clip(np.asarray(velocity_m_s, dtype=np.float64).reshape(-1) / cfg.v_max_m_s, -1.0, 1.0)
        if not (f.shape == df.shape == u.shape) or f.size == 0:
            raise ValueError(f"behaviour_clone needs equal-length non-empty samples, got {f.shape}, {df.shape}, {u.shape}")
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(df)) and np.all(np.isfinite(u))):
            raise ValueError("behaviour_clone: demonstrations hold NaN/inf")
        if cfg.mirror_augment:
            f, df, u = np.concatenate([f, -f]), np.concatenate([df, -df]), np.concatenate([u, -u])
        return torch.as_tensor(self.normalise(f, df)), torch.as_tensor(u)

    def behaviour_clone(
        self, force_n: np.ndarray, dforce_n: np.ndarray, velocity_m_s: np.ndarray, epochs: int | None = None,
        batch_size: int = 256,
    ) -> list[float]:
        """Fit the actor's mean to demonstrated per-axis speeds (the imitation warm start).

        Minimises ``mean((squash(mu(S)) - v / v_max)^2)`` over the samples (mirrored too when
        ``mirror_augment``) with Adam at ``bc_lr`` for ``epochs`` passes (default
        ``config.bc_epochs``) in shuffled mini-batches from the learner's generator. sigma is
        left where it is; the critic is untouched.

        Parameters
        ----------
        force_n, dforce_n, velocity_m_s : ndarray, shape (n,)
            Per-axis leader force (N), its change per control cycle (N) and follower speed (m/s).

        Returns
        -------
        list of float
            Mean loss per epoch (normalised speed units squared).
        """
        cfg = self.config
        n_ep = cfg.bc_epochs if epochs is None else int(epochs)
        s, target = self._demo_tensors(force_n, dforce_n, velocity_m_s)
        opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.bc_lr)
        losses: list[float] = []
        n = s.shape[0]
        for _ in range(n_ep):
            order = torch.as_tensor(self.rng.permutation(n))
            total = 0.0
            for i in range(0, n, batch_size):
                idx = order[i : i + batch_size]
                mu, _ = self.actor(s[idx])
                loss = ((squash_torch(mu, cfg.squash) - target[idx]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += float(loss.detach()) * idx.shape[0]
            losses.append(total / n)
        return losses

    # ---------------------------------------------------------------------- save/load
    def save(self, directory: str | Path, rig: Rig | None = None) -> Path:
        """Write ``model.pt`` (state_dict) and ``config.json`` (config and rig) into ``directory`` atomically.

        ``rig`` (default :attr:`rig_` when set, else :meth:`ACConfig.rig`) must have this config's
        cycle and velocity limit (refused otherwise, naming both).
        """
        use = rig if rig is not None else getattr(self, "rig_", None)
        use = use if use is not None else self.config.rig()
        _config_agrees(self.config, use, "the rig given to save()")
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        state = {f"actor.{k}": v for k, v in self.actor.state_dict().items()}
        state.update({f"critic.{k}": v for k, v in self.critic.state_dict().items()})
        _atomic_torch_save(state, d / MODEL_FILE)
        meta = {
            "kind": CHECKPOINT_KIND,
            "config": self.config.to_json(),
            "seed": self.seed,
            "n_updates": self.n_updates_,
            "rig": use.to_dict(),
            "versions": {"torch": torch.__version__, "numpy": np.__version__},
        }
        write_text_atomic(d / CONFIG_FILE, json.dumps(meta, indent=2))
        self.rig_ = use
        return d

    @classmethod
    def load(
        cls, directory: str | Path, expected_config: ACConfig | None = None, rig: Rig | None = None
    ) -> ImitationActorCritic:
        """Load a checkpoint written by :meth:`save`.

        Parameters
        ----------
        directory : path
            Checkpoint folder holding ``model.pt`` and ``config.json``.
        expected_config : ACConfig, optional
            When given, the checkpoint must have been made with exactly this config.
        rig : Rig, optional
            The run's rig: a checkpoint trained at another control cycle or under other safety
            limits is refused. The stored rig is kept in :attr:`rig_` (a checkpoint written before
            rigs were stored: :meth:`ACConfig.rig`, with a ``RigNotice``).

        Raises
        ------
        FileNotFoundError, ValueError
            Missing files, another kind of checkpoint, or a config mismatch (the message names
            the differing fields); :class:`~myocollab.rig.RigMismatch` for another rig (both
            values named).
        """
        d = Path(directory)
        cfg_path, model_path = d / CONFIG_FILE, d / MODEL_FILE
        for p in (cfg_path, model_path):
            if not p.is_file():
                raise FileNotFoundError(f"controller checkpoint file {p} not found")
        try:
            meta = json.loads(cfg_path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{cfg_path}: not valid JSON ({exc})") from exc
        if meta.get("kind") != CHECKPOINT_KIND:
            raise ValueError(f"{cfg_path}: kind is {meta.get('kind')!r}, expected {CHECKPOINT_KIND!r}")
        try:
            config = ACConfig.from_json(meta["config"])
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{cfg_path}: controller config is not valid for this version ({exc})") from exc
        if expected_config is not None and config != expected_config:
            diff = {
                f.name: (getattr(config, f.name), getattr(expected_config, f.name))
                for f in fields(ACConfig)
                if getattr(config, f.name) != getattr(expected_config, f.name)
            }
            detail = ", ".join(f"{k}: checkpoint {a!r} vs requested {b!r}" for k, (a, b) in diff.items())
            raise ValueError(f"checkpoint {d} was made with another controller config ({detail}); refusing to load")
        agent = cls(config, seed=int(meta.get("seed", 0)))
        state = torch.load(model_path, map_location="cpu", weights_only=True)
        try:
            agent.actor.load_state_dict({k[6:]: v for k, v in state.items() if k.startswith("actor.")})
            agent.critic.load_state_dict({k[7:]: v for k, v in state.items() if k.startswith("critic.")})
        except RuntimeError as exc:
            raise ValueError(f"{model_path} does not match the networks of its config.json: {exc}") from exc
        agent.n_updates_ = int(meta.get("n_updates", 0))
        what = f"checkpoint {d}"
        stored = stored_rig(meta.get("rig"), what=what, default=config.rig())
        _config_agrees(config, stored, f"{cfg_path} rig")
        agent.rig_ = stored
        if rig is not None:
            rig.check(stored, what=what, parts=CONTROLLER_RIG_FIELDS)
        return agent

    def training_state(self) -> dict[str, Any]:
        """Optimiser and RNG state for resuming (tensors and plain values only)."""
        return {
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "torch_gen": self.torch_gen.get_state(),
            "n_updates": self.n_updates_,
        }

    def load_training_state(self, d: dict[str, Any], numpy_rng_state: dict[str, Any] | None = None) -> None:
        """Inverse of :meth:`training_state` (and the replay rng's ``bit_generator.state``)."""
        self.actor_opt.load_state_dict(d["actor_opt"])
        self.critic_opt.load_state_dict(d["critic_opt"])
        self.torch_gen.set_state(d["torch_gen"])
        self.n_updates_ = int(d["n_updates"])
        if numpy_rng_state is not None:
            self.rng.bit_generator.state = numpy_rng_state


def _show(x: Any) -> str:
    return x.name if isinstance(x, RewardReading) else repr(x)


def _config_agrees(config: ACConfig, rig: Rig, what: str) -> None:
    """Refuse a ``rig`` whose cycle or velocity limit is not ``config``'s (both named)."""
    bad = []
    if not math.isclose(rig.timing.control_cycle_s, config.cycle_s, rel_tol=1e-9):
        bad.append(f"timing.control_cycle_s: {what} {rig.timing.control_cycle_s:g} vs ACConfig.cycle_s {config.cycle_s:g}")
    if not math.isclose(rig.limits.v_max_m_s, config.v_max_m_s, rel_tol=1e-9):
        bad.append(f"limits.v_max_m_s: {what} {rig.limits.v_max_m_s:g} vs ACConfig.v_max_m_s {config.v_max_m_s:g}")
    if bad:
        raise RigMismatch(f"{what} disagrees with the controller config ({'; '.join(bad)})")


def check_world(
    config: ACConfig,
    *,
    cycle_s: float | None = None,
    v_max_m_s: float | None = None,
    reward: RewardReading | None,
    source: str = "controller",
    rig: Rig | None = None,
) -> None:
    """Refuse a controller trained for another world (cycle, speed limit, state layout, reward reading).

    The cycle and speed limit are ``rig``'s when given, else ``cycle_s`` and ``v_max_m_s``.

    Raises
    ------
    ValueError
        Naming every differing field with both values.
    """
    if rig is not None:
        cycle_s, v_max_m_s = rig.timing.control_cycle_s, rig.limits.v_max_m_s
    if cycle_s is None or v_max_m_s is None:
        raise ValueError("check_world needs a rig or both cycle_s and v_max_m_s")
    here = {"cycle_s": float(cycle_s), "v_max_m_s": float(v_max_m_s), "state_layout": STATE_LAYOUT}
    if reward is not None:
        here["reward"] = reward  # type: ignore[assignment]
    bad = []
    for k, v in here.items():
        mine = getattr(config, k)
        same = math.isclose(mine, v, rel_tol=1e-9) if isinstance(v, float) else mine == v
        if not same:
            bad.append(f"{k}: {source} {_show(mine)} vs this run {_show(v)}")
    if bad:
        raise ValueError(f"{source} was trained for another world ({'; '.join(bad)}); refusing to use it")


@kernel
def _actor_mean(
    f: np.ndarray, df: np.ndarray, force_max: float, dforce_max: float, clip: float,
    w1: np.ndarray, b1: np.ndarray, w2: np.ndarray, b2: np.ndarray, wm: np.ndarray, bm: np.ndarray,
    out: np.ndarray,
) -> None:
    """``out[i] = mu(clip([f_i / force_max, df_i / dforce_max]))`` per axis (Eq. 19's mean).

    ``w1`` (H, 2), ``b1`` (H,), ``w2`` (H, H), ``b2`` (H,), ``wm`` (1, H), ``bm`` (1,): the
    :class:`Actor`'s ``body`` and ``mu`` parameters. NaN states propagate (as ``np.clip``).
    """
    hid = w1.shape[0]
    h1 = np.empty(hid)
    for i in range(f.shape[0]):
        s0 = f[i] / force_max
        s1 = df[i] / dforce_max
        if s0 > clip:
            s0 = clip
        elif s0 < -clip:
            s0 = -clip
        if s1 > clip:
            s1 = clip
        elif s1 < -clip:
            s1 = -clip
        for j in range(hid):
            a = s0 * w1[j, 0] + s1 * w1[j, 1] + b1[j]
            h1[j] = a if (a > 0.0 or a != a) else 0.0  # ReLU; NaN propagates as in torch
        acc = 0.0
        for j in range(hid):
            a = 0.0
            for m in range(hid):
                a += h1[m] * w2[j, m]
            a += b2[j]
            if a != a:
                acc += a
            elif a > 0.0:
                acc += a * wm[0, j]
        out[i] = acc + bm[0]


class ImitationACController:
    """The trained actor as a :class:`myocollab.interfaces.Controller` (deterministic ``mu``).

    Parameters
    ----------
    agent : ImitationActorCritic
        The learner whose actor is used (not modified).
    name : str
        Label in reports.
    """

    def __init__(self, agent: ImitationActorCritic, name: str = "proposed") -> None:
        self.agent = agent
        self.name = name
        self.nonfinite_commands_ = 0
        self._weights: tuple[np.ndarray, ...] = ()
        self._weights_actor: Actor | None = None
        self._kernel: Any = None

    def reset(self) -> None:
        """Stateless between cycles; nothing to reset."""

    def warm_up(self) -> None:
        """Compile (or load from the on-disk cache) the actor kernel now, not in the first cycle.

        numba loads machine code for the argument types of a kernel's first call (~5 ms from the
        cache), so :meth:`mean_np` is called once on zeros (float64 (3,), as the loop passes)."""
        self.mean_np(np.zeros(3), np.zeros(3))

    def _mean_weights(self) -> tuple[np.ndarray, ...]:
        """Numpy views (no copy) of the actor's body and mean-head parameters.

        The views share memory with the torch parameters, so optimiser steps and
        ``load_state_dict`` (both in place) are seen; another actor object re-fetches them.
        """
        actor = self.agent.actor
        if actor is not self._weights_actor:
            names = ("body.0.weight", "body.0.bias", "body.2.weight", "body.2.bias", "mu.weight", "mu.bias")
            params = [actor.get_parameter(n) for n in names]
            self._weights = tuple(p.detach().numpy() for p in params)
            self._weights_actor = actor
        return self._weights

    def mean_np(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """The actor's mean ``mu`` (pre-squash) of the normalised states of ``force_n``, ``dforce_n`` (3,).

        :meth:`ImitationActorCritic.normalise` then :meth:`Actor.forward`'s mean (two ReLU
        layers, linear head) in one compiled kernel, without torch-eager call overhead
        (~0.4 ms per call at batch 3); equal to ``policy(normalise(...))[0]`` to
        floating-point rounding (tested to 1e-12). Shape (3,).
        """
        cfg = self.agent.config
        w1, b1, w2, b2, wm, bm = self._mean_weights()
        f = np.asarray(force_n, dtype=np.float64).reshape(-1)
        df = np.asarray(dforce_n, dtype=np.float64).reshape(-1)
        if self._kernel is None:
            self._kernel = _actor_mean.compiled()
        out = np.empty(f.shape[0])
        self._kernel(f, df, float(cfg.force_max_n), float(cfg.dforce_max_n), float(cfg.state_clip),
                     w1, b1, w2, b2, wm, bm, out)
        return out

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """``v = squash(mu(S_d)) * v_max`` per axis, through ``sanitize_velocity``; shape (3,), m/s."""
        cfg = self.agent.config
        mu = self.mean_np(force_n, dforce_n)
        out = sanitize_velocity(squash_np(mu, cfg.squash) * cfg.v_max_m_s, cfg.v_max_m_s)
        if out.nonfinite:
            self.nonfinite_commands_ += 1
            log.warning("ImitationACController: non-finite policy output %s; commanding zero velocity", mu)
        return out.velocity_m_s

    @classmethod
    def load(
        cls, directory: str | Path, name: str = "proposed", *, cycle_s: float | None = None,
        v_max_m_s: float | None = None, reward: RewardReading | None = None, rig: Rig | None = None,
    ) -> ImitationACController:
        """Controller from a checkpoint folder (see :meth:`ImitationActorCritic.load`).

        With ``rig``, a checkpoint for another cycle or other safety limits is refused
        (:class:`~myocollab.rig.RigMismatch`, both values named). When ``cycle_s`` and
        ``v_max_m_s`` are given (and optionally ``reward``), a checkpoint trained for another
        world is refused (:func:`check_world`).
        """
        agent = ImitationActorCritic.load(directory, rig=rig)
        if reward is not None and rig is not None:
            check_world(agent.config, rig=rig, reward=reward, source=f"checkpoint {directory}")
        if cycle_s is not None and v_max_m_s is not None:
            check_world(agent.config, cycle_s=cycle_s, v_max_m_s=v_max_m_s, reward=reward, source=f"checkpoint {directory}")
        return cls(agent, name=name)


def _atomic_torch_save(obj: Any, path: Path) -> None:
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)
