"""The workstation protocol's insertion pushes (issue 12 deviation ``workstation-insertion``)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_workstation import _kinematic_run as _run  # the protocol driving the calibration robot directly

from myocollab.sim.participant import Participant
from myocollab.sim.participant.protocol import Workstation


def _insertion_pushes(p: np.ndarray, f: np.ndarray, h: np.ndarray, ws: Workstation) -> np.ndarray:
    """Held samples within 3 cm (x-y) of the hole and below its height + 1 cm, pressing down 5-15 N
    with under 3 N lateral."""
    near = (np.linalg.norm(p[:, :2] - np.asarray(ws.hole_m)[:2], axis=1) < 0.03) & (p[:, 2] < ws.hole_m[2] + 0.01)
    push = (f[:, 2] < -5.0) & (f[:, 2] > -15.0) & (np.linalg.norm(f[:, :2], axis=1) < 3.0)
    return h & near & push


def test_default_has_no_insertion_pushes_and_p0_is_the_default_stream() -> None:
    p0, f0, _, proto0 = _run(200.0, seed=5)
    pz, fz, _, protoz = _run(200.0, seed=5, insertion_push_p=0.0)
    np.testing.assert_array_equal(p0, pz)
    np.testing.assert_array_equal(f0, fz)
    assert proto0.insertion_push_s == 0.0 and protoz.insertion_push_s == 0.0


def test_insertion_pushes_press_down_at_the_hole() -> None:
    p0, f0, h0, proto0 = _run(600.0, seed=1)
    p1, f1, h1, proto1 = _run(600.0, seed=1, insertion_push_p=1.0)
    assert proto1.insertion_push_s > 20.0
    n0 = int(_insertion_pushes(p0, f0, h0, proto0.ws).sum())
    n1 = int(_insertion_pushes(p1, f1, h1, proto1.ws).sum())
    assert n1 > 300 and n1 > 5 * max(n0, 1)  # from (almost) none to seconds of them (25 vs 614 here)
    # the protocol elsewhere is unchanged in kind: holds still hold, the force stays smooth
    moving = np.linalg.norm(np.diff(p1, axis=0), axis=1) > 0
    assert not np.any(moving & h1[1:])
    assert np.abs(np.diff(f1, axis=0)).max() < 6.0


def test_insertion_push_fields_are_validated_by_name_and_recorded_only_when_used() -> None:
    ok = Workstation.peg_in_hole((0.5, 0.0, 0.3))
    for field, kw in {
        "insertion_push_p": {"insertion_push_p": 1.5},
        "insertion_push_n": {"insertion_push_n": (0.0, 3.0)},
        "insertion_lateral_n": {"insertion_lateral_n": -1.0},
    }.items():
        with pytest.raises(ValueError, match=field):
            replace(ok, **kw)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="insertion_push_n"):
        replace(ok, insertion_push_n=(5.0, 1.0))
    assert "insertion_push_p" not in ok.to_dict()
    used = replace(ok, insertion_push_p=0.5).to_dict()
    assert used["insertion_push_p"] == 0.5 and used["insertion_push_n"] == [1.0, 15.0]


def test_calibration_protocols(tmp_path: Path) -> None:
    from myocollab.experiments.calibration import (
        CALIBRATION_PROTOCOLS,
        INSERTION_PUSH_P,
        calibrate_participant,
        calibration_workstation,
    )

    person = Participant(4)
    assert calibration_workstation(person, "workstation") == person.workstation()
    ins = calibration_workstation(person, "workstation-insertion")
    assert ins == replace(person.workstation(), insertion_push_p=INSERTION_PUSH_P) and 0 < INSERTION_PUSH_P <= 1
    assert calibration_workstation(person, "free_guiding") is None
    with pytest.raises(ValueError, match=r"calibration protocol must be one of .*'dance'"):
        calibration_workstation(person, "dance")
    with pytest.raises(ValueError, match="dance"):
        calibrate_participant(4, tmp_path / "bad", seconds=1.0, protocol="dance", model="ridge")
    assert not (tmp_path / "bad").exists()  # nothing written
    assert set(CALIBRATION_PROTOCOLS) >= {"workstation", "workstation-insertion", "free_guiding"}
    rec = person.simulate_session(2.0, 1, workstation=ins)
    assert rec.meta["workstation"]["insertion_push_p"] == INSERTION_PUSH_P


def test_assembly_compare_refuses_an_unknown_calibration_protocol(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from myocollab.cli import app

    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "a"), "--force-path", "estimated",
                                   "--calibration-protocol", "dance"])
    assert res.exit_code == 2 and "--calibration-protocol" in res.output and "dance" in res.output
    assert not (tmp_path / "a").exists()
