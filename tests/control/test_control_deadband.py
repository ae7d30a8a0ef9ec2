"""The descent deadband (issue 12 deviation): hand-computed cases, continuity, wrapper, validation."""

from __future__ import annotations

import numpy as np
import pytest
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


class _Echo:
    """Records what it was given; commands force / 1000."""

    def __init__(self) -> None:
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []
        self.resets = 0
        self.nonfinite_commands_ = 7

    def reset(self) -> None:
        self.resets += 1

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        self.seen.append((f.copy(), df.copy()))
        return f / 1000.0


def test_wrapper_filters_force_and_keeps_dforce_the_difference_of_what_it_sees() -> None:
    inner = _Echo()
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
