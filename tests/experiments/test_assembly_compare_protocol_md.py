"""The ``### Protocol`` block of ``assembly_compare.md``: each stored protocol field in words, nothing when absent.

The records are built with the writers themselves (``DescentDeadband.to_dict``, ``ForceLowPass.to_dict``,
``calibration_record``), so a renamed key breaks these tests rather than silently dropping a line.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest

from myocollab.control.deadband import DescentDeadband
from myocollab.control.lowpass import ForceLowPass
from myocollab.experiments.assembly_tables import protocol_lines, table_markdown
from myocollab.experiments.calibration import REHEARSAL_SEED_BASE, calibration_record

TRUE = "true force + sensor noise"
EST = "estimated (EMG force model)"
_STAT = {"mean": 1.0, "std": 0.1, "ci_low": 0.9, "ci_high": 1.1, "n": 2}
_SUMMARY = {m: dict(_STAT) for m in ("comfort", "smoothness", "time_s", "error_mm", "success_rate")}


def _result(protocol: dict[str, Any], participants: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """A saved result with one ADC summary per participant (default: participant 1 on the true force)."""
    parts = participants if participants is not None else {"1": {"force_path": TRUE}}
    return {"protocol": protocol,
            "participants": {k: {"participant_seed": int(k), "controllers": {"ADC": {"summary": _SUMMARY}}, **v}
                             for k, v in parts.items()}}


def _protocol_block(md: str) -> list[str]:
    """The list items under ``### Protocol`` (empty when there is no block)."""
    if "### Protocol" not in md:
        return []
    return [ln for ln in md.split("### Protocol", 1)[1].splitlines() if ln.startswith("- ")]


BASE = {"trials": 2, "budget": "smoke", "seed": 0, "reward_reading": "cumulative-pooled", "arm": "light",
        "table5_controllers": ["proposed", "ADC"]}

#: field -> (its value as the compare stores it, the line that must then appear)
FIELDS: dict[str, tuple[Any, str]] = {
    "descent_deadband": (DescentDeadband(3.0, down_n=2.5).to_dict(),
                         "- Descent deadband (a deviation): while the operator pushes down, lateral forces up to 3 N "
                         "are removed (larger ones reduced by 3 N); it starts at a 2.5 N downward push and is full "
                         "at 5 N; every controller sees the force through it in the trials"),
    "deadband_in_training": (True, "- Deadband in training (a further deviation): the learned controllers are also "
                                   "trained seeing the force through the descent deadband"),
    "force_lowpass": (ForceLowPass(0.1, cycle_s=0.05, axes="xy").to_dict(),
                      "- Force low-pass (a deviation): first-order, time constant 0.1 s on the x, y axes (before the "
                      "deadband); every controller sees the force through it in the trials"),
    "lowpass_in_training": (True, "- Low-pass in training (a further deviation): the learned controllers are also "
                                  "trained seeing the force through the low-pass"),
    "policy_damping": ({"scale": 1.0, "controllers": ["proposed"]},
                       "- Policy damping (a deviation): proposed evaluated with 1 x ADC's derivative term (Eq. 28's "
                       "k_d dF/dt) added to its command; training unchanged"),
    "calibration": (calibration_record(seconds=300.0, protocol="free_guiding", seeds=3, rehearsal_trials=10),
                    "- Calibration (options that differ from the defaults): 300 s session; free_guiding protocol; an "
                    "ensemble of 3 AGA-TGNN seeds per participant (estimates averaged); 10 rehearsal trials "
                    f"(reference follower on the true force, episode seeds {REHEARSAL_SEED_BASE} + i) trained on "
                    "beside the session"),
}


def test_an_old_style_result_still_renders() -> None:
    """A result from before these keys (only ``trials``, as the early runs stored): tables and two plain lines."""
    md = table_markdown(_result({"trials": 2}))
    assert md.startswith("### Table 4 — 2 trials per controller, participant 1, force path: " + TRUE)
    assert _protocol_block(md) == [f"- Force path in the trials: {TRUE}", "- Run: 2 trials per controller"]
    # nothing known at all: no block
    assert protocol_lines({"protocol": {}, "participants": {}}) == []
    assert protocol_lines({"participants": {}}) == []


def test_a_default_run_states_arm_path_and_run_only() -> None:
    items = _protocol_block(table_markdown(_result(dict(BASE))))
    assert items == ["- Participant arm: light", f"- Force path in the trials: {TRUE}",
                     "- Run: 2 trials per controller, training budget smoke, training seed 0, reward reading "
                     "cumulative-pooled"]
    assert not any("deviation" in it for it in items)


@pytest.mark.parametrize("field", list(FIELDS))
def test_each_field_renders_its_line_only_when_present(field: str) -> None:
    value, line = FIELDS[field]
    with_it = _protocol_block(table_markdown(_result({**BASE, field: value})))
    without = _protocol_block(table_markdown(_result(dict(BASE))))
    assert line in with_it
    assert line not in without
    assert len(with_it) == len(without) + 1  # exactly one line more, the others unchanged
    assert [it for it in with_it if it != line] == without


def test_all_fields_together_in_a_fixed_order() -> None:
    proto = {**BASE, **{f: v for f, (v, _) in FIELDS.items()}}
    items = _protocol_block(table_markdown(_result(proto)))
    lines = [line for _, line in FIELDS.values()]
    assert [it for it in items if it in lines] == lines


def test_the_arm_is_stated() -> None:
    items = _protocol_block(table_markdown(_result({**BASE, "arm": "myoarm"})))
    assert items[0] == "- Participant arm: myoarm"


def test_training_on_the_true_force_is_stated_with_the_evaluation_path() -> None:
    parts = {"4": {"force_path": EST, "training_force_path": TRUE}}
    items = _protocol_block(table_markdown(_result({**BASE, "train_force_path": "true"}, parts)))
    assert f"- Force path in the trials: {EST}" in items
    assert (f"- Force path in training (a deviation): {TRUE}; the learned controllers are trained on it, the trials "
            "run on the path above") in items
    # the same run without the deviation: the trials' path only
    plain = _protocol_block(table_markdown(_result(dict(BASE), {"4": {"force_path": EST}})))
    assert not any("in training" in it for it in plain) and f"- Force path in the trials: {EST}" in plain


def test_participants_on_different_paths_are_named() -> None:
    parts = {"1": {"force_path": TRUE}, "2": {"force_path": EST, "training_force_path": TRUE}}
    items = _protocol_block(table_markdown(_result({**BASE, "train_force_path": "true"}, parts)))
    assert f"- Force path in the trials: participant 1: {TRUE}; participant 2: {EST}" in items
    # both train on the true force (participant 1 because it evaluates on it): one value
    assert any(it.startswith(f"- Force path in training (a deviation): {TRUE}; ") for it in items)


def test_saved_force_models_are_listed_per_participant() -> None:
    cal = calibration_record(force_models={4: [Path("runs/p4/seed0"), Path("runs/p4/seed1")], 5: ["runs/p5/seed0"]})
    items = _protocol_block(table_markdown(_result({**BASE, "calibration": cal}, {"4": {"force_path": EST},
                                                                                  "5": {"force_path": EST}})))
    assert ("- Force models (saved folders, --force-model): participant 4: `runs/p4/seed0`, `runs/p4/seed1` (2-seed "
            "ensemble, estimates averaged); participant 5: `runs/p5/seed0`") in items
    assert not any(it.startswith("- Calibration") for it in items)  # no calibration option differs


@pytest.mark.parametrize(("kw", "text"), [
    ({"seconds": 300.0}, "300 s session"),
    ({"protocol": "workstation-insertion"}, "workstation-insertion protocol"),
    ({"seeds": 3}, "an ensemble of 3 AGA-TGNN seeds per participant (estimates averaged)"),
    ({"rehearsal_trials": 5}, f"5 rehearsal trials (reference follower on the true force, episode seeds "
                              f"{REHEARSAL_SEED_BASE} + i) trained on beside the session"),
])
def test_each_calibration_option_alone(kw: dict[str, Any], text: str) -> None:
    items = _protocol_block(table_markdown(_result({**BASE, "calibration": calibration_record(**kw)})))
    assert f"- Calibration (options that differ from the defaults): {text}" in items


def test_an_unknown_calibration_key_is_shown_not_dropped() -> None:
    items = _protocol_block(table_markdown(_result({**BASE, "calibration": {"seconds": 300.0, "model": "lstm"}})))
    assert "- Calibration (options that differ from the defaults): 300 s session; model: lstm" in items


def test_rendering_does_not_change_the_result() -> None:
    proto = {**BASE, **{f: v for f, (v, _) in FIELDS.items()}, "train_force_path": "true"}
    res = _result(proto, {"4": {"force_path": EST, "training_force_path": TRUE}})
    before = copy.deepcopy(res)
    table_markdown(res)
    assert res == before


def test_a_table5_only_run_gets_the_block_after_its_table() -> None:
    md = table_markdown(_result(dict(BASE), {"4": {"force_path": EST}}))
    assert md.startswith("### Table 5")
    assert md.index("### Table 5") < md.index("### Protocol")
