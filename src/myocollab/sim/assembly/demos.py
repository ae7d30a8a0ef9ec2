"""Simulated leader-follower demonstrations (paper section 3.3.2, Figures 5-6).

The leader is the simulated operator (:class:`~myocollab.sim.assembly.operator.SimulatedOperator`)
who sees the task; the follower is a blindfolded person (:class:`HumanFollower`) who moves the
peg where the leader's force tells them, at most 0.02 m/s per axis. Both act in the same MuJoCo
world as the robot trials (the follower's velocity drives the end effector), through the
environment with the ``force_path="true"`` route: the leader's hand force measured by a force
sensor with noise. Each demonstration records, per control cycle, the force the follower felt
``F[t]`` and the velocity it answered with ``V[t]`` as a :class:`myocollab.data.demos.Demonstration`;
its ``meta`` keeps the leader's planned sub-motion per sample (``phase``), the outcome and the
seeds.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from myocollab.data.demos import Demonstration
from myocollab.interfaces import OBS_LAYOUT
from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.sim.assembly.follower import FollowerParams, HumanFollower

__all__ = ["HumanFollower", "FollowerParams", "simulate_demos", "simulate_demo"]


def simulate_demo(
    leader_seed: int,
    follower_seed: int,
    episode_seed: int,
    config: AssemblyConfig | None = None,
    demo_id: str = "",
) -> Demonstration:
    """One leader-follower demonstration.

    Parameters
    ----------
    leader_seed, follower_seed : int
        Identities of the leader (operator habits) and of the follower.
    episode_seed : int
        Seed of the trial's noise.
    config : AssemblyConfig, optional
        The world.
    demo_id : str
        Id stored in ``meta["demo_id"]``.

    Returns
    -------
    Demonstration
        ``t`` (N,) s at the control rate, ``force`` (N, 3) N felt by the follower, ``velocity``
        (N, 3) m/s the follower moved with; ``meta["phase"]`` the leader's planned sub-motion
        per sample.
    """
    from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward

    cfg = config if config is not None else AssemblyConfig()
    # no reward: the default skill criteria are extracted from these demonstrations
    env = CollabAssemblyEnv(participant_seed=leader_seed, force_path="true", config=cfg, reward=NullReward())
    follower = HumanFollower(FollowerParams.sample(follower_seed), dt_s=cfg.control_cycle_s)
    obs, info = env.reset(seed=episode_seed)
    follower.reset()
    t, fs, vs, phases = [], [], [], []
    last: dict[str, Any] = info
    for k in range(cfg.max_cycles):
        f, df = OBS_LAYOUT.split(obs)
        v = follower.act(f, df)
        t.append(k * cfg.control_cycle_s)
        fs.append(f)
        phases.append(str(last["phase"]))
        obs, _, terminated, truncated, last = env.step(v)
        vs.append(last["velocity_cmd"])
        if terminated or truncated:
            break
    summary = env.trial_summary()
    env.close()
    meta: dict[str, Any] = {
        "demo_id": demo_id,
        "fs_hz": 1.0 / cfg.control_cycle_s,
        "source": "myocollab.sim.assembly.demos",
        "phase": phases,
        "leader_seed": int(leader_seed),
        "follower_seed": int(follower_seed),
        "episode_seed": int(episode_seed),
        "success": bool(summary["success"]),
        "safety_stop": bool(summary["safety_stop"]),
        "assembly_time_s": summary["assembly_time_s"],
        "assembly_error_mm": float(summary["assembly_error_mm"]),
        "peak_contact_force_n": float(summary["peak_contact_force_n"]),
    }
    return Demonstration(t=np.asarray(t), force=np.asarray(fs), velocity=np.asarray(vs), meta=meta)


def simulate_demos(
    n: int,
    seed: int = 0,
    config: AssemblyConfig | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[Demonstration]:
    """``n`` leader-follower demonstrations, each with its own leader, follower and noise.

    Parameters
    ----------
    n : int
        Number of demonstrations (>= 1).
    seed : int
        Master seed; demonstration ``i`` uses seeds derived from ``(seed, i)``.
    config : AssemblyConfig, optional
        The world.
    progress : callable, optional
        Called with ``i`` after each demonstration (for progress bars).

    Returns
    -------
    list of Demonstration
        Ids ``"0"`` .. ``str(n - 1)``.
    """
    if n < 1:
        raise ValueError(f"simulate_demos: n must be >= 1, got {n}")
    out = []
    for i in range(n):
        s = np.random.SeedSequence([int(seed), i]).generate_state(3)
        out.append(simulate_demo(int(s[0]), int(s[1]), int(s[2]), config=config, demo_id=str(i)))
        if progress is not None:
            progress(i)
    return out
