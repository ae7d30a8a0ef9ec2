"""`myocollab skill extract` and `myocollab skill score`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.demos import Demonstration, write_demos
from myocollab.skill.criteria import SkillCriteria, extract_skill

runner = CliRunner()


def _demos() -> list[Demonstration]:
    out = []
    for k in range(2):
        t = np.arange(120) * 0.05
        sign = np.array([1.0, -1.0, 1.0])
        f = sign * (5.0 + 3.0 * np.sin(2 * np.pi * 0.3 * t[:, None] + k + np.arange(3)))
        out.append(Demonstration(t=t, force=f, velocity=0.002 * f, meta={"demo_id": f"d{k}"}))
    return out


def test_extract_writes_criteria(tmp_path: Path) -> None:
    src = write_demos(_demos(), tmp_path / "demos.csv")
    js = tmp_path / "out" / "crit.json"
    res = runner.invoke(app, ["skill", "extract", "--demos", str(src), "--json", str(js)])
    assert res.exit_code == 0, res.output
    d = json.loads(js.read_text())
    crit = SkillCriteria.from_dict({k: v for k, v in d.items() if k != "source"})
    assert crit.equals(extract_skill(_demos(), 0.05), atol=1e-9)
    assert "F_imt" in res.output and len(d["f_imt_n"]) == 3 and "f_imt_overall_n" in d


def test_extract_errors(tmp_path: Path) -> None:
    js = tmp_path / "c.json"
    res = runner.invoke(app, ["skill", "extract", "--demos", str(tmp_path / "none.csv"), "--json", str(js)])
    assert res.exit_code == 2 and not js.exists()
    src = write_demos(_demos(), tmp_path / "demos.csv")
    res = runner.invoke(app, ["skill", "extract", "--demos", str(src), "--json", str(js), "--dt", "0.01"])
    assert res.exit_code == 2 and "upsample" in res.output and not js.exists()


def test_score_demos_against_their_criteria(tmp_path: Path) -> None:
    src = write_demos(_demos(), tmp_path / "demos.csv")
    js = tmp_path / "crit.json"
    assert runner.invoke(app, ["skill", "extract", "--demos", str(src), "--json", str(js)]).exit_code == 0
    out = tmp_path / "scores.json"
    res = runner.invoke(app, ["skill", "score", "--demos", str(src), "--criteria", str(js), "--json", str(out)])
    assert res.exit_code == 0, res.output
    rows = json.loads(out.read_text())["trials"]
    assert [r["trial"] for r in rows] == ["d0", "d1"]
    for r in rows:
        assert 0.8 < r["comfort"] < 1.2 and 0.8 < r["smoothness"] < 1.2 and r["aligned_fraction"] == 1.0
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    res = runner.invoke(app, ["skill", "score", "--demos", str(src), "--criteria", str(bad)])
    assert res.exit_code == 2 and "format" in res.output
