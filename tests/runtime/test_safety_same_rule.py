"""One safety rule: the environment (training), the evaluation loop (``run_trial``) and the runtime
loop give the same outcome on the same inputs: a NaN request, an over-speed request, a stale EMG
stream, an estimated force and a contact force above 50 N, a NaN force estimate.

Alignment: runtime cycle ``k`` reads its inputs (contact, EMG, the force estimate), then commands
``request[k]``. In the environment the inputs that precede command ``k`` are those observed at the
end of step ``k - 1`` (or by ``reset`` for ``k = 0``); the contact of step ``k - 1``'s physics is the
contact before command ``k``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np
import pytest

from myocollab.runtime.clock import FakeClock
from myocollab.runtime.loop import OnlineLoop
from myocollab.runtime.robot import KinematicRobot
from myocollab.runtime.safety import SafetyLayer
from myocollab.runtime.sources import Chunk, ScriptedSource
from myocollab.safety import SafetyRule, Stop, sanitize_velocity
from myocollab.sim.assembly import AssemblyConfig
from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward

N = 6  # cycles per scenario
OK = np.array([0.01, -0.004, 0.002])
#: The bits both sides share (the runtime adds operator, fault and overrun).
SHARED = int(Stop.FORCE | Stop.CONTACT | Stop.WATCHDOG | Stop.NONFINITE_FORCE | Stop.NONFINITE_VELOCITY | Stop.CLAMPED)


@dataclass
class Scenario:
    name: str
    requests: list[np.ndarray] = field(default_factory=lambda: [OK.copy() for _ in range(N)])
    forces: list[np.ndarray] = field(default_factory=lambda: [np.array([2.0, 1.0, 0.5]) for _ in range(N)])
    fresh: list[bool] = field(default_factory=lambda: [True] * N)
    contact_n: list[float] = field(default_factory=lambda: [0.0] * N)


def _scenarios() -> list[Scenario]:
    nan_req = Scenario("nan request")
    nan_req.requests[2] = np.array([0.01, np.nan, 0.0])
    fast = Scenario("over-speed")
    fast.requests[2] = np.array([0.05, -0.05, 0.01])
    stale = Scenario("stale emg")
    stale.fresh[2] = stale.fresh[3] = False
    force = Scenario("estimate above 50 N")
    force.forces[3] = np.array([40.0, 31.0, 0.0])  # 50.6 N
    contact = Scenario("contact above 50 N")
    contact.contact_n[3] = 51.0
    nan_force = Scenario("nan estimate")
    nan_force.forces[2] = np.array([np.nan, 0.0, 0.0])
    return [nan_req, fast, stale, force, contact, nan_force]


SCENARIOS = _scenarios()


class _ScriptedForce:
    """ForceSource returning the next scripted estimate on every update (the caller skips stale cycles)."""

    def __init__(self, forces: list[np.ndarray], fresh: list[bool]) -> None:
        self.values = [f for f, ok in zip(forces, fresh, strict=True) if ok]

    def reset(self) -> None:
        self.k = 0

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        v = self.values[min(self.k, len(self.values) - 1)]
        self.k += 1
        return v.copy()


class _ScriptedController:
    def __init__(self, requests: list[np.ndarray]) -> None:
        self.requests = requests
        self.k = 0

    def reset(self) -> None:
        pass

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        return self.requests[self.k].copy()


def run_runtime(sc: Scenario) -> tuple[list[np.ndarray], list[int], int]:
    """Commands, shared flags per cycle and the latched bits of the runtime loop."""
    clock = FakeClock(0.0)
    chunks = [Chunk(np.zeros((50, 6)), k * 0.05 + np.arange(50) / 1000.0) if ok else None for k, ok in enumerate(sc.fresh)]
    emg = ScriptedSource(chunks, 6, name="emg")
    ctl = _ScriptedController(sc.requests)
    robot = KinematicRobot(clock, contact_force_fn=lambda p: np.array([0.0, 0.0, sc.contact_n[ctl.k]]))
    loop = OnlineLoop(emg=emg, force_source=_ScriptedForce(sc.forces, sc.fresh), controller=ctl, robot=robot,
                      clock=clock, cycle_s=0.05)
    cmds, flags = [], []
    for k in range(N):
        ctl.k = k
        rec = loop.step().record
        cmds.append(rec.v_command_m_s)
        flags.append(rec.flags & SHARED)
        clock.advance(0.05)
    return cmds, flags, int(loop.safety.latched)


class _StaleStream:
    """Wraps the participant stream: chunks without EMG when the script says stale."""

    def __init__(self, inner: object, fresh: list[bool]) -> None:
        self.inner, self.fresh, self.k = inner, fresh, 0

    def reset(self, *args: object, **kw: object) -> None:
        self.k = 0
        self.inner.reset(*args, **kw)  # type: ignore[attr-defined]

    def step(self, hand: np.ndarray, force: np.ndarray, n: int) -> object:
        chunk = self.inner.step(hand, force, n)  # type: ignore[attr-defined]
        ok = self.fresh[min(self.k, len(self.fresh) - 1)]
        self.k += 1
        if ok:
            return chunk
        return SimpleNamespace(emg=chunk.emg[:0], angles_deg=chunk.angles_deg[:0], in_reach=True,
                               force_measured_n=chunk.force_measured_n)


def make_env(sc: Scenario) -> CollabAssemblyEnv:
    env = CollabAssemblyEnv(force_source=_ScriptedForce(sc.forces, sc.fresh), reward=NullReward(),
                            config=AssemblyConfig(time_limit_s=2.0), force_warmup_s=0.0)
    env._stream = _StaleStream(env._stream, sc.fresh)
    physics_step = env.physics.step_cycle
    counter = {"k": 0}

    def step_cycle(v: np.ndarray):  # the contact before command k+1 arises in step k's physics
        res = physics_step(v)
        counter["k"] += 1
        c = sc.contact_n[min(counter["k"], N - 1)]
        return replace(res, contact_force_max_n=max(res.contact_force_max_n, c))

    env.physics.step_cycle = step_cycle  # type: ignore[method-assign]
    return env


def run_env(sc: Scenario) -> tuple[list[np.ndarray], list[int], int, dict]:
    """Commands, shared flags per step and the latched bits of the environment (ends at a stop)."""
    env = make_env(sc)
    env.reset(seed=0)
    cmds, flags = [], []
    info: dict = {}
    for k in range(N):
        _, _, term, trunc, info = env.step(sc.requests[k])
        cmds.append(info["velocity_cmd"])
        flags.append(info["safety_flags"] & SHARED)
        if term or trunc:
            break
    return cmds, flags, env.safety_rule.latched, info


@pytest.mark.parametrize("sc", SCENARIOS, ids=lambda s: s.name)
def test_env_and_runtime_give_the_same_safety_outcome(sc: Scenario) -> None:
    r_cmd, r_flags, r_latched = run_runtime(sc)
    e_cmd, e_flags, e_latched, info = run_env(sc)
    n = len(e_cmd)
    for k in range(n):
        np.testing.assert_array_equal(e_cmd[k], r_cmd[k], err_msg=f"{sc.name}: command {k}")
    assert e_flags == r_flags[:n]
    # on a latched stop the environment ends the episode; the runtime keeps commanding zero
    latch_bits = int(Stop.FORCE | Stop.CONTACT)
    assert e_latched & latch_bits == r_latched & latch_bits
    if r_latched & latch_bits:
        assert info["safety_stop"] and all(not np.any(c) for c in r_cmd[n:])
    else:
        assert n == N and not info["safety_stop"]


def test_expected_outcomes_by_hand() -> None:
    """What the shared outcome is, stated once per scenario (on the runtime's side)."""
    out = {sc.name: run_runtime(sc) for sc in SCENARIOS}
    cmd, flags, _ = out["nan request"]
    assert not np.any(cmd[2]) and flags[2] == int(Stop.NONFINITE_VELOCITY) and np.allclose(cmd[3], OK)
    cmd, flags, _ = out["over-speed"]
    np.testing.assert_array_equal(cmd[2], [0.02, -0.02, 0.01])
    assert flags[2] == int(Stop.CLAMPED)
    cmd, flags, _ = out["stale emg"]
    assert np.allclose(cmd[2], OK) and not np.any(cmd[3]) and flags[3] == int(Stop.WATCHDOG)
    assert np.allclose(cmd[4], OK)
    cmd, flags, latched = out["estimate above 50 N"]
    assert latched & Stop.FORCE and not np.any(cmd[3]) and not np.any(cmd[5]) and np.allclose(cmd[2], OK)
    cmd, flags, latched = out["contact above 50 N"]
    assert latched & Stop.CONTACT and not np.any(cmd[3]) and not np.any(cmd[5])
    cmd, flags, _ = out["nan estimate"]
    assert not np.any(cmd[2]) and flags[2] == int(Stop.NONFINITE_FORCE) and np.allclose(cmd[3], OK)


def test_the_env_and_the_runtime_hold_the_same_rule_object() -> None:
    env = CollabAssemblyEnv(reward=NullReward(), config=AssemblyConfig(time_limit_s=1.0))
    layer = SafetyLayer()
    assert type(env.safety_rule) is SafetyRule and type(layer.rule) is SafetyRule
    assert env.safety_rule.limits == layer.rule.limits


def test_evaluation_loop_runs_under_the_rule() -> None:
    """``run_trial`` (Tables 4-5) steps the environment, so its trials obey the same rule."""
    from myocollab.control.evaluation import run_trial
    from myocollab.sim.assembly.env import default_criteria

    cfg = AssemblyConfig(time_limit_s=1.0)
    crit = default_criteria(cfg)
    env = CollabAssemblyEnv(reward=NullReward(), config=cfg)

    class Fast:
        def reset(self) -> None: ...

        def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
            return np.array([0.5, np.nan if f[0] > 1e9 else -0.5, 0.0])

    class Bad:
        def reset(self) -> None: ...

        def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
            return np.array([np.nan, 0.01, 0.0])

    _, trace = run_trial(env, Fast(), seed=0, criteria=crit)
    v = np.asarray(trace.velocity_m_s)
    assert v.shape == (20, 3) and np.all(v[:, 0] == 0.02) and np.all(v[:, 1] == -0.02)
    _, trace = run_trial(env, Bad(), seed=0, criteria=crit)
    assert not np.any(trace.velocity_m_s)
    sc = Scenario("estimate above 50 N in evaluation")
    sc.forces[3] = np.array([0.0, 0.0, 60.0])
    res, _ = run_trial(make_env(sc), _Const(OK), seed=0, criteria=crit)
    assert res.safety_stop and not res.success


class _Const:
    def __init__(self, v: np.ndarray) -> None:
        self.v = v

    def reset(self) -> None: ...

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        return self.v.copy()


@pytest.mark.parametrize("v", [[0.01, -0.005, 0.0], [0.5, -0.03, 0.019], [np.nan, 0, 0], [np.inf, 0, 0], [-0.0, 1e-9, -1.0]])
def test_rule_command_matches_sanitize_velocity(v: list[float]) -> None:
    rule, out = SafetyRule(), np.empty(3)
    flags = rule.command(np.asarray(v, dtype=float), out)
    s = sanitize_velocity(np.asarray(v, dtype=float))
    np.testing.assert_array_equal(out, s.velocity_m_s)
    assert bool(flags & Stop.NONFINITE_VELOCITY) == s.nonfinite and bool(flags & Stop.CLAMPED) == s.clamped


def test_rule_validates_its_limits() -> None:
    for kw, field_name in (({"v_max_m_s": 0.0}, "v_max_m_s"), ({"f_stop_n": -1.0}, "f_stop_n"),
                           ({"watchdog_cycles": 0}, "watchdog_cycles")):
        with pytest.raises(ValueError, match=field_name):
            SafetyRule(**kw)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        SafetyRule().command(np.zeros(4), np.empty(3))
