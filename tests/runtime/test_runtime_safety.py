"""The safety layer: every path to a stop, and the clamp/NaN rule at the boundary."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from myocollab.runtime.config import SafetyConfig
from myocollab.runtime.safety import OperatorStop, SafetyLayer, Stop

Z = np.zeros(3)


def decide(layer: SafetyLayer, v, *, fresh=True, force=Z, contact=Z, late=0, op=False):
    return layer.decide(
        np.asarray(v, dtype=float),
        fresh={"emg": fresh},
        force_n=np.asarray(force, dtype=float),
        contact_force_n=np.asarray(contact, dtype=float),
        late_streak=late,
        operator_stop=op,
    )


def test_passes_small_request_unchanged() -> None:
    d = decide(SafetyLayer(), [0.01, -0.005, 0.0])
    np.testing.assert_array_equal(d.velocity_m_s, [0.01, -0.005, 0.0])
    assert d.flags == Stop.NONE and not d.stopped


def test_clamps_each_axis_to_v_max() -> None:
    d = decide(SafetyLayer(), [0.5, -0.03, 0.019])
    np.testing.assert_allclose(d.velocity_m_s, [0.02, -0.02, 0.019])
    assert d.flags & Stop.CLAMPED and not d.stopped


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_request_gives_zero(bad: float) -> None:
    d = decide(SafetyLayer(), [0.01, bad, 0.0])
    np.testing.assert_array_equal(d.velocity_m_s, Z)
    assert d.flags & Stop.NONFINITE_VELOCITY and d.stopped


def test_nonfinite_force_gives_zero_and_clears() -> None:
    layer = SafetyLayer()
    d = decide(layer, [0.01, 0, 0], force=[np.nan, 0, 0])
    assert d.stopped and d.flags & Stop.NONFINITE_FORCE
    d = decide(layer, [0.01, 0, 0])
    assert not d.stopped


def test_watchdog_stops_after_two_stale_cycles_and_recovers(caplog: pytest.LogCaptureFixture) -> None:
    layer = SafetyLayer(SafetyConfig(watchdog_cycles=2))
    assert not decide(layer, [0.01, 0, 0], fresh=False).stopped  # one stale cycle tolerated
    with caplog.at_level(logging.WARNING, logger="myocollab.runtime"):
        d = decide(layer, [0.01, 0, 0], fresh=False)
    assert d.stopped and d.flags & Stop.WATCHDOG
    np.testing.assert_array_equal(d.velocity_m_s, Z)
    assert "watchdog" in caplog.text and "emg" in caplog.text
    assert not decide(layer, [0.01, 0, 0], fresh=True).stopped


def test_estimated_force_above_limit_latches_until_reset(caplog: pytest.LogCaptureFixture) -> None:
    layer = SafetyLayer()
    assert not decide(layer, [0.01, 0, 0], force=[30, 30, 0]).stopped  # |F| = 42.4 N
    with caplog.at_level(logging.ERROR, logger="myocollab.runtime"):
        d = decide(layer, [0.01, 0, 0], force=[40, 31, 0])  # |F| = 50.6 N
    assert d.stopped and d.flags & Stop.FORCE
    assert "estimated force" in caplog.text and "50" in caplog.text
    d = decide(layer, [0.01, 0, 0], force=Z)  # force gone: still stopped (latched)
    assert d.stopped and d.flags & Stop.FORCE
    layer.reset()
    assert not decide(layer, [0.01, 0, 0]).stopped


def test_contact_force_latches() -> None:
    layer = SafetyLayer()
    assert decide(layer, [0.01, 0, 0], contact=[0, 0, 51]).flags & Stop.CONTACT
    assert decide(layer, [0.01, 0, 0]).stopped
    assert decide(layer, [0.01, 0, 0], contact=[np.nan, 0, 0]).flags & Stop.CONTACT  # unknown contact: stop


def test_operator_stop_latches() -> None:
    layer = SafetyLayer()
    d = decide(layer, [0.01, 0, 0], op=True)
    assert d.stopped and d.newly_stopped and d.flags & Stop.OPERATOR
    d = decide(layer, [0.01, 0, 0], op=False)
    assert d.stopped and not d.newly_stopped


def test_operator_stop_button_is_thread_safe_and_keeps_first_reason() -> None:
    op = OperatorStop()
    assert not op.triggered
    op.trigger("key 'q'")
    op.trigger("signal SIGINT")
    assert op.triggered and op.reason == "key 'q'"
    op.clear()
    assert not op.triggered


def test_deadline_policy_stop_after() -> None:
    layer = SafetyLayer(SafetyConfig(max_consecutive_overruns=2))
    assert not decide(layer, [0.01, 0, 0], late=1).stopped
    d = decide(layer, [0.01, 0, 0], late=2)
    assert d.stopped and d.flags & Stop.OVERRUN
    assert not decide(layer, [0.01, 0, 0], late=0).stopped


def test_deadline_policy_ignore() -> None:
    layer = SafetyLayer(SafetyConfig(deadline_policy="ignore"))
    assert not decide(layer, [0.01, 0, 0], late=50).stopped


def test_fault_latch_logs_once(caplog: pytest.LogCaptureFixture) -> None:
    layer = SafetyLayer()
    with caplog.at_level(logging.ERROR, logger="myocollab.runtime"):
        layer.latch(Stop.FAULT, "stream 'emg' lost")
        layer.latch(Stop.FAULT, "stream 'emg' lost")
    assert caplog.text.count("stream 'emg' lost") == 1
    assert decide(layer, [0.01, 0, 0]).stopped


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"v_max_m_s": 0.05}, "v_max_m_s"),
        ({"v_max_m_s": 0.0}, "v_max_m_s"),
        ({"f_stop_n": -1.0}, "f_stop_n"),
        ({"watchdog_cycles": 0}, "watchdog_cycles"),
        ({"deadline_policy": "panic"}, "deadline_policy"),
        ({"max_consecutive_overruns": 0}, "max_consecutive_overruns"),
    ],
)
def test_safety_config_validation(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        SafetyConfig(**kwargs)
