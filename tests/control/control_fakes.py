"""Stand-ins shared by the control tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np


class EchoController:
    """Records the (force, dforce) it is given and commands force / 1000; ``nonfinite_commands_``
    is a counter the wrappers must pass through."""

    def __init__(self, nonfinite_commands: int = 0) -> None:
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []
        self.resets = 0
        self.nonfinite_commands_ = nonfinite_commands

    def reset(self) -> None:
        self.resets += 1

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        self.seen.append((f.copy(), df.copy()))
        return f / 1000.0


class ReplayEnv(gym.Env):
    """A stand-in env replaying recorded observations ``[F, dF(, p, v)]`` (one per step; ``extra``: with p, v)."""

    def __init__(self, obs: np.ndarray, extra: bool = False) -> None:
        from myocollab.interfaces import ObsLayout

        self.obs = obs
        self.obs_layout = ObsLayout(extra=extra)
        self.observation_space = gym.spaces.Box(-200.0, 200.0, shape=(obs.shape[1],), dtype=np.float64)
        self.action_space = gym.spaces.Box(-0.02, 0.02, shape=(3,), dtype=np.float64)
        self.t = 0

    def reset(self, *, seed: int | None = None, options: object = None) -> tuple[np.ndarray, dict[str, object]]:
        self.t = 0
        return self.obs[0].copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, object]]:
        self.t += 1
        return self.obs[self.t].copy(), 0.0, self.t == len(self.obs) - 1, False, {}

    def close(self) -> None:
        pass


def compare_wiring(monkeypatch: Any, out: Path, **kw: Any) -> tuple[dict[str, Any], list[Any], list[tuple[Any, Any]]]:
    """Run the compare with ADC on one smoke trial, recording the env each training factory builds and the
    ``(env, controller)`` each evaluation gets: ``(result, train_envs, eval_envs)``."""
    import myocollab.experiments.assembly_compare as ac

    train_envs: list[Any] = []
    eval_envs: list[tuple[Any, Any]] = []
    real_build, real_eval = ac.build_controllers, ac.evaluate_controller

    def spy_build(setup: Any, *a: Any, **k: Any) -> Any:
        train_envs.append(setup.env_factory("assembly"))
        return real_build(setup, *a, **k)

    def spy_eval(name: str, ctl: Any, env_factory: Any, *a: Any, **k: Any) -> Any:
        eval_envs.append((env_factory("assembly"), ctl))
        return real_eval(name, ctl, env_factory, *a, **k)

    monkeypatch.setattr(ac, "build_controllers", spy_build)
    monkeypatch.setattr(ac, "evaluate_controller", spy_eval)
    res = ac.run_assembly_compare(out, trials=1, budget="smoke", include=["ADC"], **kw)
    return res, train_envs, eval_envs


def captured_compare(monkeypatch: Any, tmp_path: Path, *args: str) -> tuple[Any, dict[str, Any]]:
    """Invoke `assembly compare --out tmp_path/o ARGS` with run_assembly_compare replaced by a recorder (no
    training): ``(CLI result, the keyword arguments it was called with)``."""
    from typer.testing import CliRunner

    import myocollab.experiments.assembly_compare as ac
    from myocollab.cli import app

    seen: dict[str, Any] = {}

    def fake(out: Path, **kw: Any) -> dict[str, Any]:
        seen.update(kw)
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "assembly_compare.md").write_text("ok\n")
        return {"wall_seconds": 0.0}

    monkeypatch.setattr(ac, "run_assembly_compare", fake)
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), *args])
    return res, seen
