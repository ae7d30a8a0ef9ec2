"""The reward probe: which behaviour does the expert reward (Eq. 18) pay for?

Fixed force-to-speed policies — zero speed, bang-bang ``0.02 sign(F)``, and proportional maps
``v = k F`` over a range of gains — run one episode each in the pre-training and the assembly
world, with exploration-like Gaussian noise of several standard deviations added to the
command on all three axes. Each episode's ``(F, v)`` pairs (the force the policy responded to
and the speed it commanded, the pairing of the environment's reward) are scored under every
requested :class:`~myocollab.skill.reward.RewardReading` with
:func:`~myocollab.skill.reward.expert_reward_trace`, so the readings see the same motion.

A reward whose best-paid fixed policy does not assemble cannot teach a learner to assemble;
this table is how we found that our first reading (per axis over a 20-cycle window) pays
bang-bang motion more than a proportional response that assembles.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.config import V_MAX_M_S
from myocollab.interfaces import OBS_LAYOUT
from myocollab.safety import sanitize_velocity
from myocollab.skill.reward import PAPER_READING, SLIDING20_READING, RewardReading, expert_reward_trace

#: Proportional gains of the probe, mm/s per N.
DEFAULT_GAINS_MM_S_N: tuple[float, ...] = (0.5, 1.0, 2.0, 5.0, 10.0)
#: Command noise levels of the probe, in units of v_max (the actor's normalised action units).
DEFAULT_NOISE: tuple[float, ...] = (0.0, 0.05, 0.1, 0.3)

__all__ = ["DEFAULT_GAINS_MM_S_N", "DEFAULT_NOISE", "FunctionController", "probe_controllers", "probe_markdown",
           "reward_probe"]


class FunctionController:
    """A fixed force-to-speed map as a Controller, with optional command noise.

    Parameters
    ----------
    fn : callable
        ``fn(F (3,), dF (3,)) -> v (3,)`` m/s.
    noise : float
        Standard deviation of Gaussian noise added to every axis of the command, in units of
        ``v_max`` (0 = none).
    seed : int
        Seeds the noise generator (reset restarts it).
    """

    def __init__(self, fn: Callable[[np.ndarray, np.ndarray], np.ndarray], noise: float = 0.0, seed: int = 0) -> None:
        if not (np.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise must be finite and >= 0, got {noise}")
        self.fn, self.noise, self.seed = fn, float(noise), int(seed)
        self._rng = np.random.default_rng(self.seed)

    def reset(self) -> None:
        """Restart the noise generator."""
        self._rng = np.random.default_rng(self.seed)

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """``sanitize_velocity(fn(F, dF) + noise)``, shape (3,), m/s."""
        v = np.asarray(self.fn(np.asarray(force_n), np.asarray(dforce_n)), dtype=np.float64)
        if self.noise > 0:
            v = v + self.noise * V_MAX_M_S * self._rng.standard_normal(3)
        return sanitize_velocity(v).velocity_m_s


def _proportional(gain_mm_s_n: float) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    return lambda f, df: 1e-3 * gain_mm_s_n * f


def probe_controllers(
    checkpoint: str | Path | None = None, gains_mm_s_n: Sequence[float] = DEFAULT_GAINS_MM_S_N
) -> dict[str, Callable[[float], Any]]:
    """The probe's policies as factories ``make(noise) -> Controller``: zero, bang-bang, one per gain, a checkpoint."""
    makers: dict[str, Callable[[float], Any]] = {
        "zero speed": lambda s: FunctionController(lambda f, df: np.zeros(3), s),
        f"bang-bang {V_MAX_M_S:g} sign(F)": lambda s: FunctionController(lambda f, df: V_MAX_M_S * np.sign(f), s),
    }
    for g in gains_mm_s_n:
        makers[f"proportional {g:g} mm/s per N"] = (lambda gg: (lambda s: FunctionController(_proportional(gg), s)))(g)
    if checkpoint is not None:
        from myocollab.control.actor_critic import ImitationACController

        learned = ImitationACController.load(checkpoint)

        def make_learned(s: float) -> Any:
            return FunctionController(learned.act, s)

        makers[f"learned ({Path(checkpoint).name})"] = make_learned
    return makers


def reward_probe(
    makers: dict[str, Callable[[float], Any]],
    participant_seed: int = 1,
    seed: int = 123,
    modes: Sequence[str] = ("pretrain", "assembly"),
    noise_levels: Sequence[float] = DEFAULT_NOISE,
    readings: Sequence[RewardReading] = (PAPER_READING, SLIDING20_READING),
) -> list[dict[str, Any]]:
    """Mean per-cycle expert reward that fixed policies earn, per mode, noise level and reading.

    One episode per (mode, policy, noise) with ``env.reset(seed=seed)`` on the true-force path
    and the environment's default criteria.

    Returns
    -------
    list of dict
        ``mode``, ``controller``, ``noise``, ``reading``, ``reward_mean`` (scalar per cycle),
        ``reward_axes`` (3,), ``success``, ``cycles``.
    """
    from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward, default_criteria

    rows = []
    for mode in modes:
        env = CollabAssemblyEnv(participant_seed=participant_seed, mode=mode, reward=NullReward())
        crit = default_criteria(env.config)
        for name, make in makers.items():
            for noise in noise_levels:
                ctl = make(float(noise))
                obs, _ = env.reset(seed=seed)
                ctl.reset()
                fs: list[np.ndarray] = []
                vs: list[np.ndarray] = []
                info: dict[str, Any] = {}
                done = False
                while not done:  # bounded by the time limit
                    f, df = OBS_LAYOUT.split(obs)
                    obs, _, te, tr, info = env.step(ctl.act(f, df))
                    fs.append(f)
                    vs.append(np.asarray(info["velocity_cmd"], dtype=np.float64))
                    done = bool(te or tr)
                for rd in readings:
                    r = expert_reward_trace(np.asarray(fs), np.asarray(vs), crit, rd, dt_s=env.config.control_cycle_s)
                    rows.append({
                        "mode": mode, "controller": name, "noise": float(noise), "reading": rd.name,
                        "reward_mean": float(r.mean()), "reward_axes": r.mean(axis=0).tolist(),
                        "success": bool(info["trial"]["success"]), "cycles": len(fs),
                    })
        env.close()
    return rows


def probe_markdown(rows: Sequence[dict[str, Any]], command: str) -> str:
    """The probe as Markdown tables, one per (mode, reading): policies down, noise levels across."""
    lines = [f"Command: `{command}`", ""]
    keys = sorted({(r["mode"], r["reading"]) for r in rows}, key=lambda k: (k[0] != "assembly", k))
    for mode, reading in keys:
        sub = [r for r in rows if r["mode"] == mode and r["reading"] == reading]
        noises = sorted({r["noise"] for r in sub})
        names = list(dict.fromkeys(r["controller"] for r in sub))
        lines += [f"### {mode}, reward reading `{reading}` — mean reward per cycle (success at that noise)", "",
                  "| policy | " + " | ".join(f"noise {n:g}" for n in noises) + " |",
                  "|---|" + "---|" * len(noises)]
        for name in names:
            cells = []
            for n in noises:
                r = next(x for x in sub if x["controller"] == name and x["noise"] == n)
                mark = " ✓" if (mode == "assembly" and r["success"]) else ""
                cells.append(f"{r['reward_mean']:.3f}{mark}")
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    lines.append("✓: the episode assembled (assembly mode). Noise in units of v_max on every axis.")
    return "\n".join(lines) + "\n"
