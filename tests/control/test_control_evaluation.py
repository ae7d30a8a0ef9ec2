"""Evaluation loop: a non-finite policy output commands zero and is counted in the table."""

from __future__ import annotations

import numpy as np

from myocollab.control.evaluation import evaluate_controller, run_trial, summarise
from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.sim.assembly.env import CollabAssemblyEnv, default_criteria

SHORT = AssemblyConfig(time_limit_s=1.0)


class _NaNEveryOther:
    """Commands NaN on every other cycle, a proportional speed otherwise."""

    def __init__(self) -> None:
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        self.k += 1
        return np.full(3, np.nan) if self.k % 2 else 0.002 * np.asarray(force_n)


def test_non_finite_commands_move_nothing_and_are_counted() -> None:
    env = CollabAssemblyEnv(participant_seed=1, config=SHORT)
    crit = default_criteria(env.config)
    res, trace = run_trial(env, _NaNEveryOther(), seed=5, criteria=crit, name="nan")
    n = SHORT.max_cycles
    assert res.nonfinite_commands == (n + 1) // 2 and res.duration_s == n * SHORT.control_cycle_s
    v = np.asarray(trace.velocity_m_s)
    np.testing.assert_array_equal(v[0::2], 0.0)  # the NaN cycles were executed as zero velocity
    assert np.all(np.isfinite(v))
    s = summarise([res, res])
    assert s["n_nonfinite_commands"] == 2 * res.nonfinite_commands


def test_evaluation_is_seeded() -> None:
    def factory(mode: str) -> CollabAssemblyEnv:
        return CollabAssemblyEnv(participant_seed=1, config=SHORT, mode=mode)

    crit = default_criteria(SHORT)

    class P:
        def reset(self) -> None: ...

        def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
            return 0.002 * f

    a, _ = evaluate_controller("p", P(), factory, crit, trials=2)
    b, _ = evaluate_controller("p", P(), factory, crit, trials=2)
    assert [r.comfort for r in a] == [r.comfort for r in b]  # same seeds, same trials
    assert a[0].comfort != a[1].comfort  # trial i has its own seed


def test_parallel_trials_equal_serial_in_trial_order() -> None:
    from dataclasses import asdict

    from myocollab.control.baselines import AdaptiveAdmittanceController

    def factory(mode: str) -> CollabAssemblyEnv:
        return CollabAssemblyEnv(participant_seed=2, config=AssemblyConfig(time_limit_s=2.0), mode=mode)

    crit = default_criteria(SHORT)
    serial, tr_s = evaluate_controller("adc", AdaptiveAdmittanceController(0.5, 1.5, 0.0, 10.0, cycle_s=0.05), factory, crit, trials=5)
    par, tr_p = evaluate_controller("adc", AdaptiveAdmittanceController(0.5, 1.5, 0.0, 10.0, cycle_s=0.05), factory, crit, trials=5, workers=2)
    assert [asdict(r) for r in par] == [asdict(r) for r in serial]  # exactly, in trial order
    assert [r.trial for r in par] == list(range(5))
    assert asdict(tr_p) == asdict(tr_s) and len(tr_s.t_s) > 0  # the trace of trial 0
