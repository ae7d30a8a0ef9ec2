"""The demo pipeline: configuration checks, stage wiring and the quick run (slow)."""

from __future__ import annotations

from pathlib import Path

import pytest

from myocollab.experiments.demo import DemoConfig, build_stages, run_demo


def test_quick_config_is_smaller_than_full() -> None:
    quick, full = DemoConfig.quick_config(), DemoConfig()
    assert quick.quick and not full.quick
    assert quick.participants == 1 and full.participants == 2
    assert quick.train_s < full.train_s and quick.trials < full.trials == 30
    assert full.force_seeds == 3
    assert set(quick.controllers) < set(full.controllers) and "proposed-literal" in full.controllers


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [("participants", 0, "participants"), ("train_s", 0.0, "train_s"), ("trials", 0, "trials"),
     ("control_budget", "huge", "control_budget"), ("force_path", "psychic", "force_path"),
     ("controllers", ("ADC", "PID"), "controllers"), ("controllers", (), "controllers")],
)
def test_config_refuses_nonsense(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DemoConfig(**{field: value})  # type: ignore[arg-type]


def test_stages_depend_in_order_and_cache_keys_follow_config() -> None:
    stages = build_stages(DemoConfig.quick_config())
    names = [s.name for s in stages]
    assert names == ["recordings", "force", "skill", "control"]
    for i, s in enumerate(stages):
        assert all(names.index(d) < i for d in s.depends)
    other = build_stages(DemoConfig.quick_config(seed=3))
    assert stages[0].config != other[0].config


@pytest.mark.slow
def test_quick_demo_writes_report_and_reuses_cache(tmp_path: Path) -> None:
    cfg = DemoConfig.quick_config()
    report, results = run_demo(cfg, tmp_path)
    page = report.read_text()
    for needle in ("Table 2", "Table 3", "Table 4", "Figure 3", "Figure 6", "Figure 12", "Figure 13"):
        assert needle in page
    assert not any(r.cached for r in results)
    _, again = run_demo(cfg, tmp_path)
    assert all(r.cached for r in again)
