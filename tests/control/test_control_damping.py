"""DampedController: a learned controller's command plus ADC's derivative term (issue 12 deviation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from myocollab.config import V_MAX_M_S
from myocollab.control.baselines import AdaptiveAdmittanceController
from myocollab.control.damping import DampedController


class Const:
    """A controller that always commands ``v`` and counts its resets."""

    name = "const"

    def __init__(self, v: list[float]) -> None:
        self.v = np.array(v, dtype=np.float64)
        self.resets = 0
        self.nonfinite_commands_ = 7

    def reset(self) -> None:
        self.resets += 1

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        return self.v.copy()


def _adc() -> AdaptiveAdmittanceController:
    # k_p 1 mm/s/N at |F| <= 1 N, 4 mm/s/N at |F| >= 5 N; 50 ms cycle
    return AdaptiveAdmittanceController(1.0, 4.0, 1.0, 5.0, cycle_s=0.05)


def test_derivative_term_by_hand() -> None:
    adc = _adc()
    f = np.array([0.5, 3.0, 9.0])  # k_p = 1, 2.5, 4 mm/s per N
    df = np.array([0.1, -0.2, 0.05])  # N per cycle
    kd = 0.2 * np.sqrt(np.array([1.0, 2.5, 4.0]))
    want = kd * df / 0.05 / 1000.0  # m/s
    np.testing.assert_allclose(adc.derivative_m_s(f, df), want, rtol=1e-12)
    # Eq. 28 = proportional part + this part
    np.testing.assert_allclose(adc.speed_m_s(f, df) - adc.speed_m_s(f, np.zeros(3)), want, rtol=1e-9, atol=1e-15)
    assert math.isclose(want[0], 0.2 * 1.0 * 0.1 / 0.05 / 1000.0)  # 0.4 mm/s


def test_damped_command_is_inner_plus_scaled_term() -> None:
    adc = _adc()
    inner = Const([0.001, -0.002, 0.0])
    ctl = DampedController(inner, adc, scale=0.5)
    f, df = np.array([0.5, 3.0, 9.0]), np.array([0.1, -0.2, 0.05])
    np.testing.assert_allclose(ctl.act(f, df), inner.v + 0.5 * adc.derivative_m_s(f, df), rtol=1e-12)
    # no force change: the inner command unchanged
    np.testing.assert_array_equal(ctl.act(f, np.zeros(3)), inner.v)


def test_damped_command_is_clamped_and_never_nonfinite() -> None:
    adc = _adc()
    ctl = DampedController(Const([0.019, -0.019, 0.0]), adc)
    v = ctl.act(np.zeros(3), np.array([5.0, -5.0, 0.0]))  # a 5 N jump: +-20 mm/s of damping
    np.testing.assert_array_equal(v, [V_MAX_M_S, -V_MAX_M_S, 0.0])
    np.testing.assert_array_equal(ctl.act(np.array([np.nan, 0.0, 0.0]), np.zeros(3)), np.zeros(3))
    np.testing.assert_array_equal(DampedController(Const([np.inf, 0.0, 0.0]), adc).act(np.zeros(3), np.zeros(3)), np.zeros(3))


def test_reset_and_attributes_pass_through() -> None:
    inner = Const([0.0, 0.0, 0.0])
    ctl = DampedController(inner, _adc())
    ctl.reset()
    assert inner.resets == 1
    assert ctl.name == "const"
    assert ctl.nonfinite_commands_ == 7
    assert ctl.to_dict()["scale"] == 1.0


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan"), float("inf"), "1", True])
def test_bad_scale_is_refused(scale: object) -> None:
    with pytest.raises(ValueError, match="scale must be a finite number > 0"):
        DampedController(Const([0.0, 0.0, 0.0]), _adc(), scale=scale)  # type: ignore[arg-type]


def test_compare_damps_the_named_controllers_only(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """run_assembly_compare(policy_damping=S): the controllers of DAMPED_CONTROLLERS get a DampedController inside
    the deadband with the ADC row's constants; the others are unchanged; the protocol and Markdown say so."""
    from control_fakes import compare_wiring

    import myocollab.experiments.assembly_compare as ac
    from myocollab.control.deadband import DeadbandController, DescentDeadband

    d = DescentDeadband(3.0, down_n=2.5)
    monkeypatch.setattr(ac, "DAMPED_CONTROLLERS", ("ADC",))  # the wiring on the one cheap row
    res, _, eval_envs = compare_wiring(monkeypatch, tmp_path / "d", descent_deadband=d, policy_damping=0.5)
    ctl = eval_envs[0][1]
    assert isinstance(ctl, DeadbandController) and isinstance(ctl.inner, DampedController)
    damped = ctl.inner
    assert damped.scale == 0.5 and isinstance(damped.inner, AdaptiveAdmittanceController)
    assert damped.adc.to_json() == res["participants"]["1"]["controllers"]["ADC"]["training"]["constants"]
    assert res["protocol"]["policy_damping"] == {"scale": 0.5, "controllers": ["ADC"]}
    assert "- Policy damping (a deviation): ADC evaluated with 0.5 x ADC's derivative term" in (
        tmp_path / "d" / "assembly_compare.md").read_text()
    monkeypatch.setattr(ac, "DAMPED_CONTROLLERS", ("proposed",))
    res2, _, eval_envs2 = compare_wiring(monkeypatch, tmp_path / "e", policy_damping=0.5)
    assert isinstance(eval_envs2[0][1], AdaptiveAdmittanceController)  # not in the set: not wrapped
    res3, _, eval_envs3 = compare_wiring(monkeypatch, tmp_path / "f")
    assert "policy_damping" not in res3["protocol"]  # default: no key, the paper's controller


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), True])
def test_compare_refuses_a_bad_policy_damping(tmp_path, bad: object) -> None:  # type: ignore[no-untyped-def]
    from myocollab.experiments.assembly_compare import run_assembly_compare

    with pytest.raises(ValueError, match="policy_damping must be a finite number > 0"):
        run_assembly_compare(tmp_path / "x", trials=1, budget="smoke", include=["ADC"], policy_damping=bad)  # type: ignore[arg-type]
    assert not (tmp_path / "x").exists()  # refused before anything is written


def test_cli_passes_policy_damping(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from control_fakes import captured_compare

    res, seen = captured_compare(monkeypatch, tmp_path, "--policy-damping", "1", "--trials", "1")
    assert res.exit_code == 0, res.output
    assert seen["policy_damping"] == 1.0
    res, seen = captured_compare(monkeypatch, tmp_path, "--trials", "1")
    assert res.exit_code == 0 and seen["policy_damping"] is None
    for bad in ("-1", "nan", "inf"):
        res, seen = captured_compare(monkeypatch, tmp_path, "--policy-damping", bad, "--trials", "1")
        assert res.exit_code != 0 and not seen
        assert "--policy-damping must be a finite number > 0" in res.output
