"""Evaluation of a controller on seeded assembly trials (section 4.5) and its statistics.

Every controller runs the same seeded trials ``i = 0 .. trials-1``
(``env.reset(seed=EVAL_SEED_BASE + i)``: the same operator noise and sensor noise seeds; the
operator still reacts to each controller's motion). Per trial: comfort ``R_F`` (Eq. 13) and
smoothness ``R_V`` (Eq. 16) over the whole trial against the demonstrations' criteria
(:func:`myocollab.skill.criteria.score_trial` on the force the controller saw and the velocity
it commanded — the same pairing as the demonstrations), assembly time (first insertion
> 10 mm), assembly error (Eq. 29, final XY deviation), success (inserted without a 50 N stop
within 30 s). Summaries: mean, standard deviation and a 95 % t-interval of the mean per
metric; time and error over the successful trials (the paper defines both only for a
completed assembly), comfort and smoothness over all trials. Training episodes use seeds
below ``EVAL_SEED_BASE``, so no training episode is an evaluation trial.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from myocollab.interfaces import OBS_LAYOUT, EnvFactory

#: Evaluation trial i uses ``env.reset(seed=EVAL_SEED_BASE + i)``.
EVAL_SEED_BASE = 1_000_000

__all__ = ["EVAL_SEED_BASE", "Trace", "TrialResult", "evaluate_controller", "mean_ci", "run_trial", "summarise"]


@dataclass
class TrialResult:
    """One evaluated trial."""

    controller: str
    trial: int
    seed: int
    comfort: float
    smoothness: float
    time_s: float | None
    error_mm: float
    success: bool
    safety_stop: bool
    duration_s: float
    aligned_fraction: float
    peak_contact_force_n: float
    nonfinite_commands: int = 0
    safety_reason: str | None = None


@dataclass
class Trace:
    """Operator force and robot speed over one trial (Figure 13)."""

    t_s: list[float] = field(default_factory=list)
    force_n: list[list[float]] = field(default_factory=list)
    velocity_m_s: list[list[float]] = field(default_factory=list)


def run_trial(env: Any, controller: Any, seed: int, criteria: Any, trial: int = 0, name: str = "") -> tuple[TrialResult, Trace]:
    """Run one trial of ``controller`` in ``env`` and score it.

    The controller sees the ``force`` and ``dforce`` fields of the observation
    (:class:`myocollab.interfaces.ObsLayout`) and its command goes to ``env.step`` (the
    environment applies the shared safety rule). Bounded by the environment's time limit. A
    non-finite command is executed as zero velocity by the environment and counted in
    ``nonfinite_commands``. Cycle times are the environment's ``info["t_s"]``.
    """
    from myocollab.skill.criteria import score_trial

    obs, _ = env.reset(seed=seed)
    controller.reset()
    obs = np.asarray(obs, dtype=np.float64)
    forces, vels, ts = [], [], []
    info: dict[str, Any] = {}
    done = False
    k = 0
    nonfinite = 0
    while not done:
        f, df = OBS_LAYOUT.split(obs)
        v = np.asarray(controller.act(f, df), dtype=np.float64).reshape(3)
        obs, _, term, trunc, info = env.step(v)
        nonfinite += bool(info.get("action_nonfinite", False))
        obs = np.asarray(obs, dtype=np.float64)
        forces.append(f)
        vels.append(np.asarray(info["velocity_cmd"], dtype=np.float64))
        k += 1
        ts.append(float(info["t_s"]))
        done = bool(term or trunc)
    summary = info["trial"]
    scores = score_trial(np.asarray(forces), np.asarray(vels), criteria)
    ok = bool(summary["success"])
    res = TrialResult(
        controller=name,
        trial=trial,
        seed=seed,
        comfort=float(scores.comfort),
        smoothness=float(scores.smoothness),
        time_s=float(summary["assembly_time_s"]) if ok and summary["assembly_time_s"] is not None else None,
        error_mm=float(summary["assembly_error_mm"]),
        success=ok,
        safety_stop=bool(summary["safety_stop"]),
        duration_s=float(summary["duration_s"]),
        aligned_fraction=float(scores.aligned_fraction),
        peak_contact_force_n=float(summary["peak_contact_force_n"]),
        nonfinite_commands=int(nonfinite),
        safety_reason=summary.get("safety_reason"),
    )
    trace = Trace(ts, np.asarray(forces).tolist(), np.asarray(vels).tolist())
    return res, trace


def mean_ci(values: Sequence[float], level: float = 0.95) -> dict[str, float | int | None]:
    """Mean, sample std and the ``level`` t-interval of the mean (None when fewer than 2 values)."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=np.float64)
    n = int(x.size)
    if n == 0:
        return {"mean": None, "std": None, "ci_low": None, "ci_high": None, "n": 0}
    m = float(x.mean())
    if n < 2:
        return {"mean": m, "std": None, "ci_low": None, "ci_high": None, "n": n}
    sd = float(x.std(ddof=1))
    h = float(stats.t.ppf(0.5 + level / 2, n - 1) * sd / math.sqrt(n))
    return {"mean": m, "std": sd, "ci_low": m - h, "ci_high": m + h, "n": n}


def summarise(results: Sequence[TrialResult]) -> dict[str, Any]:
    """Per-metric statistics of one controller's trials (see the module docstring)."""
    ok = [r for r in results if r.success]
    succ = [1.0 if r.success else 0.0 for r in results]
    out = {
        "comfort": mean_ci([r.comfort for r in results]),
        "smoothness": mean_ci([r.smoothness for r in results]),
        "time_s": mean_ci([r.time_s for r in ok if r.time_s is not None]),
        "error_mm": mean_ci([r.error_mm for r in ok]),
        "success_rate": mean_ci(succ),
        "n_trials": len(results),
        "n_success": len(ok),
        "n_safety_stop": sum(r.safety_stop for r in results),
        "n_nonfinite_commands": sum(r.nonfinite_commands for r in results),
        "n_stop_estimated_force": sum(r.safety_reason == "estimated_force" for r in results),
    }
    return out


#: The work of the evaluation pool's processes (set before the pool forks; inherited, not pickled).
_POOL_JOB: tuple[Any, EnvFactory, Any, str] | None = None
_POOL_ENV: Any = None


def _pool_trial(i: int) -> tuple[TrialResult, Trace | None]:
    """Trial ``i`` in a pool process: one environment per process, reused as the serial loop does."""
    global _POOL_ENV
    assert _POOL_JOB is not None
    controller, env_factory, criteria, name = _POOL_JOB
    if _POOL_ENV is None:
        _POOL_ENV = env_factory("assembly")
    r, tr = run_trial(_POOL_ENV, controller, EVAL_SEED_BASE + i, criteria, trial=i, name=name)
    return r, (tr if i == 0 else None)


def _pool_init() -> None:
    """Pool processes run torch single-threaded (no OpenMP region after the fork; a one-process share of the cores)."""
    import sys

    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def _can_fork_pool() -> bool:
    import multiprocessing

    return "fork" in multiprocessing.get_all_start_methods() and not multiprocessing.current_process().daemon


def evaluate_controller(
    name: str,
    controller: Any,
    env_factory: EnvFactory,
    criteria: Any,
    trials: int,
    progress: Any | None = None,
    workers: int = 1,
) -> tuple[list[TrialResult], Trace]:
    """All trials of one controller; returns the results (in trial order) and the trace of trial 0.

    With ``workers > 1`` the trials run in a pool of that many forked processes (each with its
    own environment from ``env_factory`` and its own copy of ``controller``; nothing needs to
    be picklable but the results). Every trial starts from ``env.reset(seed=EVAL_SEED_BASE + i)``
    and ``controller.reset()``, so the results are the serial ones (tested); state a controller
    keeps across trials outside ``reset`` (counters such as ``nonfinite_commands_``) stays in
    the workers. Falls back to the serial loop where ``fork`` is unavailable or inside a
    daemonic process.
    """
    global _POOL_JOB, _POOL_ENV
    bar = progress.add_task(f"evaluate {name}", total=trials) if progress is not None else None
    results, first = [], Trace()
    n_workers = min(int(workers), trials)
    if n_workers > 1 and _can_fork_pool():
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        _POOL_JOB, _POOL_ENV = (controller, env_factory, criteria, name), None
        try:
            with ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("fork"), initializer=_pool_init) as pool:
                for i, (r, tr) in enumerate(pool.map(_pool_trial, range(trials))):
                    results.append(r)
                    if i == 0 and tr is not None:
                        first = tr
                    if progress is not None and bar is not None:
                        progress.advance(bar)
        finally:
            _POOL_JOB = None
        return results, first
    env = env_factory("assembly")
    for i in range(trials):
        r, tr = run_trial(env, controller, EVAL_SEED_BASE + i, criteria, trial=i, name=name)
        results.append(r)
        if i == 0:
            first = tr
        if progress is not None and bar is not None:
            progress.advance(bar)
    env.close()
    return results, first
