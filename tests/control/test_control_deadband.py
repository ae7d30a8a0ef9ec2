"""The descent deadband (issue 12 deviation): hand-computed cases, continuity, wrapper, validation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from control_fakes import EchoController, ReplayEnv, compare_wiring
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.control.deadband import DeadbandController, DescentDeadband


def test_hand_computed_cases() -> None:
    d = DescentDeadband(2.0, down_n=4.0)
    # full radius (F_z <= -8 N): |F_xy| = 1.118 < 2 -> lateral zeroed; 3 N -> 3 - 2 = 1 N along x
    np.testing.assert_allclose(d.apply(np.array([1.0, 0.5, -10.0])), [0.0, 0.0, -10.0])
    np.testing.assert_allclose(d.apply(np.array([3.0, 0.0, -10.0])), [1.0, 0.0, -10.0])
    np.testing.assert_allclose(d.apply(np.array([0.0, -4.0, -9.0])), [0.0, -2.0, -9.0])
    # half radius at F_z = -6 N: r = 1 N; |F_xy| = 5 (3, 4) -> scaled by 1 - 1/5
    np.testing.assert_allclose(d.apply(np.array([3.0, 4.0, -6.0])), [2.4, 3.2, -6.0])
    # no downward push beyond 4 N: unchanged (transfer, alignment, upward)
    for f in ([15.0, 10.0, -2.0], [0.5, -0.5, 1.5], [0.2, 0.1, -4.0]):
        np.testing.assert_array_equal(d.apply(np.array(f)), f)
    # non-finite passes unchanged (the environment refuses it), never hidden
    out = d.apply(np.array([np.nan, 0.0, -10.0]))
    assert np.isnan(out[0]) and out[2] == -10.0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-40, 40), min_size=3, max_size=3), st.lists(st.floats(-1e-3, 1e-3), min_size=3, max_size=3))
def test_continuous_and_never_adds_force(f: list[float], df: list[float]) -> None:
    d = DescentDeadband(2.5)
    a, b = np.array(f), np.array(f) + np.array(df)
    ga, gb = d.apply(a), d.apply(b)
    assert np.all(np.abs(ga - gb) <= 4e-3 + 1e-12)  # Lipschitz-like: no jump
    assert np.hypot(*ga[:2]) <= np.hypot(*a[:2]) + 1e-12 and ga[2] == a[2]
    assert np.all(ga[:2] * a[:2] >= 0)  # never reverses a lateral component


def test_wrapper_filters_force_and_keeps_dforce_the_difference_of_what_it_sees() -> None:
    inner = EchoController(7)
    ctl = DeadbandController(inner, DescentDeadband(2.0))
    ctl.reset()
    forces = [np.array([1.0, 0.0, -1.0]), np.array([1.0, 0.5, -10.0]), np.array([3.0, 0.0, -10.0]), np.array([1.0, 0.0, -2.0])]
    prev = np.zeros(3)
    for f in forces:
        v = ctl.act(f, f - prev)
        prev = f
    seen_f = np.array([s[0] for s in inner.seen])
    seen_df = np.array([s[1] for s in inner.seen])
    np.testing.assert_allclose(seen_f, [[1, 0, -1], [0, 0, -10], [1, 0, -10], [1, 0, -2]])
    np.testing.assert_allclose(seen_df[1:], np.diff(seen_f, axis=0))
    np.testing.assert_allclose(seen_df[0], forces[0])
    np.testing.assert_allclose(v, [0.001, 0.0, -0.002])
    assert inner.resets == 1 and ctl.nonfinite_commands_ == 7  # counters read through


@pytest.mark.parametrize("kw", [{"lateral_n": 0.0}, {"lateral_n": -1.0}, {"lateral_n": float("inf")},
                                {"lateral_n": 1.0, "down_n": 0.0}])
def test_bad_parameters_are_refused_by_name(kw: dict[str, float]) -> None:
    name = "down_n" if "down_n" in kw else "lateral_n"
    with pytest.raises(ValueError, match=f"DescentDeadband.{name}"):
        DescentDeadband(**kw)


def test_cli_refuses_a_negative_deadband(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from typer.testing import CliRunner

    from myocollab.cli import app

    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "a"), "--descent-deadband", "-1"])
    assert res.exit_code == 2 and "--descent-deadband" in res.output and "lateral_n" in res.output
    assert not (tmp_path / "a").exists()


# ----------------------------------------------------------------------------- training through the deadband
_FORCES = np.array([[1.0, 0.0, -1.0], [1.0, 0.5, -10.0], [3.0, 0.0, -10.0], [1.0, 0.0, -2.0]])
# DescentDeadband(2.0) by hand (see test_hand_computed_cases): the force seen and its per-cycle difference
_SEEN_F = np.array([[1.0, 0.0, -1.0], [0.0, 0.0, -10.0], [1.0, 0.0, -10.0], [1.0, 0.0, -2.0]])
_SEEN_DF = np.array([[1.0, 0.0, -1.0], [-1.0, 0.0, -9.0], [1.0, 0.0, 0.0], [0.0, 0.0, 8.0]])


def _episode(env: Any) -> tuple[np.ndarray, np.ndarray]:
    from myocollab.interfaces import OBS_LAYOUT

    obs, _ = env.reset(seed=0)
    out = [obs]
    for _ in range(len(_FORCES) - 1):
        obs, *_ = env.step(np.zeros(3))
        out.append(obs)
    arr = np.array(out)
    return arr[:, OBS_LAYOUT.FORCE], arr[:, OBS_LAYOUT.DFORCE]


def test_observation_wrapper_gives_the_policy_what_the_controller_wrapper_gives_its_inner_controller() -> None:
    from myocollab.control.deadband import DeadbandObservation

    dforces = np.diff(_FORCES, axis=0, prepend=np.zeros((1, 3)))
    env = DeadbandObservation(ReplayEnv(np.hstack([_FORCES, dforces])), DescentDeadband(2.0))
    f, df = _episode(env)
    np.testing.assert_allclose(f, _SEEN_F)
    np.testing.assert_allclose(df, _SEEN_DF)
    # the same recorded sequence through DeadbandController: the inner controller sees the same pairs
    inner = EchoController(7)
    ctl = DeadbandController(inner, DescentDeadband(2.0))
    ctl.reset()
    for fk, dfk in zip(_FORCES, dforces, strict=True):
        ctl.act(fk, dfk)
    np.testing.assert_array_equal(f, np.array([s[0] for s in inner.seen]))
    np.testing.assert_array_equal(df, np.array([s[1] for s in inner.seen]))
    # reset clears the filter's memory: a second episode is the first again
    f2, df2 = _episode(env)
    np.testing.assert_array_equal(f2, f)
    np.testing.assert_array_equal(df2, df)


def test_observation_wrapper_leaves_the_extra_fields_alone() -> None:
    from myocollab.control.deadband import DeadbandObservation

    dforces = np.diff(_FORCES, axis=0, prepend=np.zeros((1, 3)))
    pv = np.arange(len(_FORCES) * 6, dtype=np.float64).reshape(len(_FORCES), 6) / 100.0
    raw = np.hstack([_FORCES, dforces, pv])
    env = DeadbandObservation(ReplayEnv(raw, extra=True), DescentDeadband(2.0))
    obs, _ = env.reset()
    rows = [obs] + [env.step(np.zeros(3))[0] for _ in range(len(_FORCES) - 1)]
    arr = np.array(rows)
    np.testing.assert_allclose(arr[:, 0:3], _SEEN_F)
    np.testing.assert_allclose(arr[:, 3:6], _SEEN_DF)
    np.testing.assert_array_equal(arr[:, 6:12], pv)
    assert arr.dtype == raw.dtype


def test_deadband_in_training_wraps_only_the_training_envs(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from myocollab.control.deadband import DeadbandObservation

    d = DescentDeadband(3.0)
    res, train_envs, eval_envs = compare_wiring(monkeypatch, tmp_path / "on", descent_deadband=d, deadband_in_training=True)
    assert isinstance(train_envs[0], DeadbandObservation) and train_envs[0].deadband == d
    assert not isinstance(eval_envs[0][0], DeadbandObservation)  # evaluation: DeadbandController, as before
    assert res["protocol"]["deadband_in_training"] is True
    # off (the default): nothing wrapped, the protocol as before (no new key)
    res, train_envs, eval_envs = compare_wiring(monkeypatch, tmp_path / "off", descent_deadband=d)
    assert not isinstance(train_envs[0], DeadbandObservation) and not isinstance(eval_envs[0][0], DeadbandObservation)
    assert "deadband_in_training" not in res["protocol"] and res["protocol"]["descent_deadband"] == d.to_dict()


def test_deadband_in_training_without_a_deadband_is_refused(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from myocollab.cli import app
    from myocollab.experiments.assembly_compare import run_assembly_compare

    with pytest.raises(ValueError, match="deadband_in_training=True needs a descent_deadband"):
        run_assembly_compare(tmp_path / "f", trials=1, budget="smoke", include=["ADC"], deadband_in_training=True)
    assert not (tmp_path / "f").exists()
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "a"), "--deadband-in-training"])
    assert res.exit_code != 0 and "--deadband-in-training" in res.output and "--descent-deadband" in res.output
    assert not (tmp_path / "a").exists()
