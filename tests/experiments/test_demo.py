"""The demo on the sweep engine: configuration checks, the cell graph, and the quick run (slow)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from myocollab.experiments.demo import ALL_ROWS, PAPER_ROWS, DemoConfig, build_cells, run_demo


def test_quick_config_is_smaller_than_full() -> None:
    quick, full = DemoConfig.quick_config(), DemoConfig()
    assert quick.quick and not full.quick
    assert quick.participants == 1 and full.participants == 2
    assert quick.train_s < full.train_s and quick.trials < full.trials == 30
    assert full.force_seeds == 3
    assert full.force_paths == ("estimated", "true")
    assert full.controllers == PAPER_ROWS and "proposed-literal" in full.controllers
    assert full.rows("estimated") == full.rows("true") == PAPER_ROWS
    assert quick.rows("estimated") == ("ADC", "proposed")
    assert set(PAPER_ROWS) < set(ALL_ROWS)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [("participants", 0, "participants"), ("train_s", 0.0, "train_s"), ("trials", 0, "trials"),
     ("force_epochs", 0, "force_epochs"), ("control_budget", "huge", "control_budget"),
     ("force_paths", ("psychic",), "force_paths"), ("force_paths", (), "force_paths"),
     ("force_paths", ("true", "true"), "force_paths"),
     ("controllers", ("ADC", "PID"), "controllers"), ("controllers", (), "controllers"),
     ("controllers", ("ADC", "ADC"), "controllers"), ("estimated_controllers", ("PID",), "estimated_controllers"),
     ("table5_controllers", (), "table5_controllers")],
)
def test_config_refuses_nonsense(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DemoConfig(**{field: value})  # type: ignore[arg-type]


def test_cell_graph_of_the_full_demo() -> None:
    cfg = DemoConfig()
    cells = build_cells(cfg)
    ids = [c.id for c in cells]
    assert len(ids) == len(set(ids))
    pos = {cid: i for i, cid in enumerate(ids)}
    for c in cells:  # upstream before downstream
        assert all(pos[uid] < pos[c.id] for _, uid in c.upstream)
    by_kind: dict[str, list[str]] = {}
    for c in cells:
        by_kind.setdefault(c.kind, []).append(c.id)
    assert by_kind["recordings"] == ["rec/p1", "rec/p2"]
    assert by_kind["skill"] == ["skill/demos"]
    # participant 1: six neural models x 3 seeds + FOS + ridge; participant 2: its own AGA-TGNN
    assert len([i for i in by_kind["force"] if i.startswith("force/p1/")]) == 6 * 3 + 2
    assert [i for i in by_kind["force"] if i.startswith("force/p2/")] == ["force/p2/aga-tgnn/s0"]
    # 5 rows x 2 paths for participant 1, proposed and ADC x 2 paths for participant 2
    assert len(by_kind["controller"]) == 5 * 2 + 2 * 2
    for c in cells:
        if c.kind != "controller":
            continue
        ups = dict(c.upstream)
        assert ups["skill"] == "skill/demos"  # rewarded with the criteria the report shows
        p = c.config["participant"]["seed"]
        if c.config["force_path"] == "estimated":
            assert ups["force_model"] == f"force/p{p}/aga-tgnn/s0"  # the participant's own calibration
        else:
            assert "force_model" not in ups


def test_priorities_put_the_long_chains_first() -> None:
    cells = {c.id: c for c in build_cells(DemoConfig())}
    # the recordings head every chain; the calibration in the estimated loop outranks a force model that feeds nothing
    assert cells["rec/p1"].priority > cells["force/p1/aga-tgnn/s0"].priority
    assert cells["force/p1/aga-tgnn/s0"].priority > cells["force/p1/aga-tgnn/s1"].priority
    assert cells["ctrl/p1/proposed/estimated/s0"].priority > cells["ctrl/p1/ADC/true/s0"].priority


def test_cell_keys_follow_the_config() -> None:
    base = {c.id: c.key for c in build_cells(DemoConfig.quick_config())}
    assert base == {c.id: c.key for c in build_cells(DemoConfig.quick_config())}
    more_trials = {c.id: c.key for c in build_cells(replace(DemoConfig.quick_config(), trials=5))}
    changed = {cid for cid in base if base[cid] != more_trials[cid]}
    assert changed == {cid for cid in base if cid.startswith("ctrl/")}
    other_demos = {c.id: c.key for c in build_cells(replace(DemoConfig.quick_config(), n_demos=4))}
    changed = {cid for cid in base if base[cid] != other_demos[cid]}
    assert changed == {"skill/demos"} | {cid for cid in base if cid.startswith("ctrl/")}


def test_only_the_true_path_needs_no_calibration_upstream() -> None:
    cfg = replace(DemoConfig.quick_config(), force_paths=("true",))
    ctrl = [c for c in build_cells(cfg) if c.kind == "controller"]
    assert {c.config["force_path"] for c in ctrl} == {"true"}
    assert all(dict(c.upstream).keys() == {"skill"} for c in ctrl)


@pytest.mark.slow
def test_quick_demo_report_and_bit_identical_summary_with_one_and_two_workers(tmp_path: Path) -> None:
    from myocollab.sweep.executors import LocalExecutor

    cfg = replace(DemoConfig.quick_config(), trials=2, force_epochs=2, train_s=40.0, test_s=20.0,
                  controllers=("ADC", "proposed"), estimated_controllers=("ADC",))
    two = run_demo(cfg, tmp_path / "w2", LocalExecutor(2))
    assert not two.failed, two.failed
    page = two.report.read_text()
    for needle in ("Table 4 (estimated force)", "Table 4 (true force)", "Table 2", "Table 3", "Figure C1",
                   "Figure 3", "Figure 6", "Figure 12", "Figure 13", "Calibration coverage"):
        assert needle in page
    assert page.index("Table 4 (estimated force)") < page.index("Table 4 (true force)") < page.index("Table 2")
    one = run_demo(cfg, tmp_path / "w1", LocalExecutor(1))
    assert (tmp_path / "w1" / "summary.json").read_bytes() == (tmp_path / "w2" / "summary.json").read_bytes()
    assert one.run["workers"] == 1 and two.run["workers"] == 2
    again = run_demo(cfg, tmp_path / "w2", LocalExecutor(2))  # everything from the cache
    assert again.run["counts"] == {"cached": len(build_cells(cfg))}
    assert json.loads((tmp_path / "w2" / "summary.json").read_text()) == two.summary


@pytest.mark.parametrize(
    ("args", "match"),
    [(["--force-path", "psychic"], "--force-path"), (["--controllers", "ADC,PID"], "PID"),
     (["--executor", "slurm"], "slurm"), (["--workers", "0"], "--workers"), (["--trials", "0"], "trials"),
     (["--calibration-s", "0"], "train_s"),
     (["--ray-address", "auto"], "--ray-address needs --executor ray")],
)
def test_cli_refuses_bad_options_before_any_cell(tmp_path: Path, args: list[str], match: str) -> None:
    from typer.testing import CliRunner

    from myocollab.cli import app

    res = CliRunner().invoke(app, ["demo", "--quick", "--out", str(tmp_path / "o"), *args])
    assert res.exit_code == 2
    assert match in " ".join(res.output.split())
    assert not (tmp_path / "o" / "cache").exists()


def test_a_run_rig_goes_into_every_cell_and_the_default_rig_into_none() -> None:
    from myocollab.rig import Rig

    base = build_cells(DemoConfig.quick_config())
    assert all("rig" not in c.config for c in base)
    assert "rig" not in DemoConfig.quick_config().to_dict()  # default runs keep their summary
    slow = Rig.build(v_max_m_s=0.01).to_dict()
    cfg = replace(DemoConfig.quick_config(), rig=slow)
    cells = build_cells(cfg)
    assert all(c.config["rig"]["limits"]["v_max_m_s"] == 0.01 for c in cells)
    keys = {c.id: c.key for c in base}
    assert all(keys[c.id] != c.key for c in cells)  # another rig never reuses a cached cell
    assert cfg.to_dict()["rig"]["limits"]["v_max_m_s"] == 0.01


def test_a_bad_run_rig_is_refused_naming_the_field() -> None:
    from myocollab.rig import Rig

    bad = Rig().to_dict()
    bad["timing"] = {**bad["timing"], "emg_fs_hz": 999.0}  # not a whole multiple of the 100 Hz model rate
    with pytest.raises(ValueError, match="emg_fs_hz"):
        DemoConfig(rig=bad)


def test_cells_take_the_run_rig_with_their_own_participant(tmp_path: Path) -> None:
    from myocollab.rig import Rig
    from myocollab.skill.criteria import SkillCriteria
    from myocollab.sweep.cells import _cell_rig, _run_skill
    from myocollab.sweep.config import ParticipantSpec

    slow = Rig.build(participant_seed=7, v_max_m_s=0.015).to_dict()
    rig = _cell_rig({"rig": slow}, ParticipantSpec(2, "myoarm", "workstation"))
    assert (rig.participant.seed, rig.participant.arm, rig.limits.v_max_m_s) == (2, "myoarm", 0.015)
    assert _cell_rig({}) == Rig()
    skill = next(c for c in build_cells(replace(DemoConfig.quick_config(), n_demos=1, rig=slow)) if c.kind == "skill")
    result, _ = _run_skill(skill, tmp_path, {})
    criteria = SkillCriteria.from_dict(result["criteria"])
    assert criteria.rig is not None and criteria.rig.limits.v_max_m_s == 0.015  # the skill artifact carries the rig


def test_cli_refuses_a_missing_rig_file_before_any_cell(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from myocollab.cli import app

    res = CliRunner().invoke(app, ["demo", "--quick", "--out", str(tmp_path / "o"), "--rig", str(tmp_path / "nope.json")])
    assert res.exit_code == 2
    assert "nope.json" in " ".join(res.output.split())
    assert not (tmp_path / "o" / "cache").exists()
