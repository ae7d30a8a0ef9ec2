"""The force low-pass (issue 12 deviation): hand-computed cases, noise reduction, wrappers, validation, wiring."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from control_fakes import EchoController, ReplayEnv, compare_wiring
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.control.deadband import DeadbandController, DescentDeadband
from myocollab.control.lowpass import ForceLowPass, LowPassController, LowPassObservation, lowpass_step


def test_alpha_and_hand_computed_steps() -> None:
    lp = ForceLowPass(tau_s=0.05 / math.log(2.0), cycle_s=0.05)  # alpha = 1 - 1/2 = 0.5 exactly
    assert lp.alpha == pytest.approx(0.5)
    # first cycle of a trial from rest: dF = F, so G[-1] = 0 -> G = 0.5 F, dG = G
    g, dg, mem = lowpass_step(lp, np.array([2.0, -4.0, 8.0]), np.array([2.0, -4.0, 8.0]), None)
    np.testing.assert_allclose(g, [1.0, -2.0, 4.0])
    np.testing.assert_allclose(dg, [1.0, -2.0, 4.0])
    # second cycle: G = 0.5 (G + F) = (1.5, -1, 2); dG = G - G_prev
    g2, dg2, mem2 = lowpass_step(lp, np.array([2.0, 0.0, 0.0]), np.array([0.0, 4.0, -8.0]), mem)
    np.testing.assert_allclose(g2, [1.5, -1.0, 2.0])
    np.testing.assert_allclose(dg2, [0.5, 1.0, -2.0])
    np.testing.assert_allclose(mem2, g2)
    # a trial that starts with a force already present (dF != F): G[-1] = F - dF
    g3, dg3, _ = lowpass_step(lp, np.array([4.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0]), None)
    np.testing.assert_allclose(g3, [3.0, 0.0, 0.0])
    np.testing.assert_allclose(dg3, [1.0, 0.0, 0.0])


def test_lateral_only_leaves_z_and_its_difference_exactly() -> None:
    lp = ForceLowPass(0.2, axes="xy")
    mem = None
    rng = np.random.default_rng(0)
    prev = np.zeros(3)
    for _ in range(20):
        f = rng.normal(0, 3, 3)
        g, dg, mem = lowpass_step(lp, f, f - prev + 0.125, mem)  # dF deliberately not F - F_prev on z
        assert g[2] == f[2] and dg[2] == (f - prev + 0.125)[2]
        prev = f


def test_white_noise_shrinks_as_the_formula_says_and_a_constant_passes() -> None:
    lp = ForceLowPass(0.2)
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 2.0, (40000, 3)) + np.array([1.0, -2.0, 0.5])
    mem, out = None, []
    prev = np.zeros(3)
    for f in x:
        g, _, mem = lowpass_step(lp, f, f - prev, mem)
        prev = f
        out.append(g)
    y = np.array(out)[200:]
    np.testing.assert_allclose(y.std(axis=0), 2.0 * math.sqrt(lp.alpha / (2 - lp.alpha)), rtol=0.03)
    np.testing.assert_allclose(y.mean(axis=0), [1.0, -2.0, 0.5], atol=0.05)


def test_nonfinite_passes_unchanged_and_keeps_the_memory() -> None:
    lp = ForceLowPass(0.1)
    mem = np.array([1.0, 2.0, 3.0])
    g, dg, mem2 = lowpass_step(lp, np.array([np.nan, 0.0, 0.0]), np.zeros(3), mem)
    assert np.isnan(g[0]) and mem2 is mem
    g, dg, mem2 = lowpass_step(lp, np.zeros(3), np.array([0.0, np.inf, 0.0]), mem)
    assert np.isinf(dg[1]) and mem2 is mem


@settings(max_examples=50, deadline=None)
@given(st.lists(st.lists(st.floats(-40, 40), min_size=3, max_size=3), min_size=1, max_size=30),
       st.floats(0.01, 2.0))
def test_wrapper_gives_dforce_as_the_difference_of_what_it_sees(forces: list[list[float]], tau: float) -> None:
    inner = EchoController(3)
    ctl = LowPassController(inner, ForceLowPass(tau))
    ctl.reset()
    prev = np.zeros(3)
    for f in map(np.array, forces):
        ctl.act(f, f - prev)
        prev = f
    seen_f = np.array([s[0] for s in inner.seen])
    seen_df = np.array([s[1] for s in inner.seen])
    np.testing.assert_allclose(seen_df[1:], np.diff(seen_f, axis=0), atol=1e-9)
    np.testing.assert_allclose(seen_df[0], seen_f[0], atol=1e-12)
    # within the input's range (a convex combination of the inputs and the zero start)
    lo = np.minimum(np.array(forces).min(axis=0), 0.0)
    hi = np.maximum(np.array(forces).max(axis=0), 0.0)
    assert np.all(seen_f >= lo - 1e-9) and np.all(seen_f <= hi + 1e-9)


def test_controller_wrapper_resets_and_reads_counters_through() -> None:
    inner = EchoController(3)
    ctl = LowPassController(inner, ForceLowPass(0.05 / math.log(2.0)))
    ctl.reset()
    ctl.act(np.array([2.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0]))
    ctl.reset()  # memory cleared: the same first cycle gives the same output
    v = ctl.act(np.array([2.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0]))
    np.testing.assert_allclose(v, [0.001, 0.0, 0.0])
    assert inner.resets == 2 and ctl.nonfinite_commands_ == 3


@pytest.mark.parametrize("kw", [{"tau_s": 0.0}, {"tau_s": -0.1}, {"tau_s": float("nan")}, {"tau_s": True},
                                {"tau_s": 0.1, "cycle_s": 0.0}, {"tau_s": 0.1, "axes": "z"}])
def test_bad_parameters_are_refused_by_name(kw: dict[str, Any]) -> None:
    name = "axes" if "axes" in kw else ("cycle_s" if "cycle_s" in kw else "tau_s")
    with pytest.raises(ValueError, match=f"ForceLowPass.{name}"):
        ForceLowPass(**kw)


def test_observation_wrapper_equals_the_controller_wrapper_and_leaves_extra_fields() -> None:
    rng = np.random.default_rng(3)
    forces = rng.normal(0, 5, (12, 3))
    dforces = np.diff(np.vstack([np.zeros(3), forces]), axis=0)
    extra = rng.normal(0, 1, (12, 6))
    obs = np.hstack([forces, dforces, extra])
    lp = ForceLowPass(0.15, axes="xy")
    env = LowPassObservation(ReplayEnv(obs, extra=True), lp)
    for _ in range(2):  # twice: reset clears the memory
        o, _ = env.reset(seed=0)
        got = [o]
        for _ in range(len(obs) - 1):
            o, *_ = env.step(np.zeros(3))
            got.append(o)
        arr = np.array(got)
        inner = EchoController(3)
        ctl = LowPassController(inner, lp)
        ctl.reset()
        for f, df in zip(forces, dforces, strict=True):
            ctl.act(f, df)
        np.testing.assert_array_equal(arr[:, 0:3], np.array([s[0] for s in inner.seen]))
        np.testing.assert_array_equal(arr[:, 3:6], np.array([s[1] for s in inner.seen]))
        np.testing.assert_array_equal(arr[:, 6:], extra)


def test_wrap_controller_puts_the_lowpass_before_the_deadband() -> None:
    from myocollab.experiments.assembly_compare import wrap_controller

    inner = EchoController(3)
    lp, db = ForceLowPass(0.05 / math.log(2.0)), DescentDeadband(2.0)
    ctl = wrap_controller(inner, db, lp)
    assert isinstance(ctl, LowPassController) and isinstance(ctl.inner, DeadbandController)
    ctl.reset()
    # F = (3, 0, -20) from rest: low-pass -> (1.5, 0, -10); deadband (full radius 2 N) -> (0, 0, -10)
    ctl.act(np.array([3.0, 0.0, -20.0]), np.array([3.0, 0.0, -20.0]))
    np.testing.assert_allclose(inner.seen[0][0], [0.0, 0.0, -10.0])
    assert wrap_controller(inner) is inner


def test_lowpass_in_training_wraps_the_training_envs_and_evaluation_wraps_the_controller(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from myocollab.control.deadband import DeadbandObservation

    lp, db = ForceLowPass(0.2), DescentDeadband(3.0)
    res, train_envs, eval_envs = compare_wiring(monkeypatch, tmp_path / "on", force_lowpass=lp, lowpass_in_training=True,
                                                descent_deadband=db, deadband_in_training=True)
    assert isinstance(train_envs[0], DeadbandObservation) and isinstance(train_envs[0].env, LowPassObservation)
    env, ctl = eval_envs[0]
    assert not isinstance(env, (LowPassObservation, DeadbandObservation))
    assert isinstance(ctl, LowPassController) and isinstance(ctl.inner, DeadbandController)
    assert res["protocol"]["force_lowpass"] == lp.to_dict() and res["protocol"]["lowpass_in_training"] is True
    # evaluation only (the default for training): the training envs are the plain ones
    res, train_envs, eval_envs = compare_wiring(monkeypatch, tmp_path / "eval", force_lowpass=lp)
    assert not isinstance(train_envs[0], LowPassObservation) and isinstance(eval_envs[0][1], LowPassController)
    assert "lowpass_in_training" not in res["protocol"]


def test_lowpass_in_training_without_a_lowpass_and_a_foreign_cycle_are_refused(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from myocollab.cli import app
    from myocollab.experiments.assembly_compare import run_assembly_compare

    with pytest.raises(ValueError, match="lowpass_in_training=True needs a force_lowpass"):
        run_assembly_compare(tmp_path / "f", trials=1, budget="smoke", include=["ADC"], lowpass_in_training=True)
    with pytest.raises(ValueError, match="cycle_s 0.01 s differs from the rig's control cycle 0.05 s"):
        run_assembly_compare(tmp_path / "f", trials=1, budget="smoke", include=["ADC"],
                             force_lowpass=ForceLowPass(0.1, cycle_s=0.01))
    assert not (tmp_path / "f").exists()
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "a"), "--lowpass-in-training"])
    assert res.exit_code == 2 and "--lowpass-in-training" in res.output and "--force-lowpass" in res.output
    for bad in (["--force-lowpass", "-0.1"], ["--force-lowpass", "0.1", "--force-lowpass-axes", "z"]):
        res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "a"), *bad])
        assert res.exit_code == 2 and "--force-lowpass" in res.output and "ForceLowPass." in res.output
    assert not (tmp_path / "a").exists()
