"""The workstation calibration protocol: it covers the assembly task's workspace and postures."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.sim.participant import Participant, ParticipantConfig
from myocollab.sim.participant.protocol import AdmittanceRobot, Workstation, WorkstationProtocol


def _kinematic_run(
    seconds: float, seed: int = 0, **ws_kw: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, WorkstationProtocol]:
    """The protocol driving the calibration robot directly (no arm model): positions, forces, holds."""
    cfg = ParticipantConfig()
    ws = Workstation.peg_in_hole(cfg.workspace_center_m, **ws_kw)  # type: ignore[arg-type]
    proto = WorkstationProtocol(cfg, np.random.default_rng(seed), ws)
    low, high = ws.walls_m()
    robot = AdmittanceRobot(cfg, ws.admittance_damping_n_s_m, low, high)
    pos = np.asarray(ws.start_m, dtype=np.float64)
    n = int(seconds * 100)
    p, f, h = np.empty((n, 3)), np.empty((n, 3)), np.empty(n, dtype=bool)
    for k in range(n):
        f[k] = proto.demand(k * 0.01, pos)
        h[k] = proto.holding
        if not proto.holding:
            pos = robot.move(pos, f[k], 0.01)
        p[k] = pos
    return p, f, h, proto


def test_peg_in_hole_workstation_matches_the_environment_mapping() -> None:
    from myocollab.sim.assembly.config import AssemblyConfig

    cfg = ParticipantConfig()
    ws = Workstation.peg_in_hole(cfg.workspace_center_m, AssemblyConfig().start_offset_m)
    c = np.asarray(cfg.workspace_center_m)
    # the environment maps handle p to c + (p - midpoint(start, hole)); hole at the origin
    start = np.array([-0.3, -0.2, 0.04])
    mid = 0.5 * start
    np.testing.assert_allclose(ws.start_m, c + start - mid)
    np.testing.assert_allclose(ws.hole_m, c - mid)
    low, high = ws.task_box_m()
    np.testing.assert_allclose(low, [c[0] - 0.15, c[1] - 0.10, c[2] - 0.02 - 0.015])
    np.testing.assert_allclose(high, [c[0] + 0.15, c[1] + 0.10, c[2] + 0.02])
    assert Participant(1).workstation() == ws


def test_protocol_sweeps_the_task_box_holds_and_pushes_every_way() -> None:
    p, f, h, proto = _kinematic_run(300.0)
    ws = proto.ws
    low, high = ws.task_box_m()
    # The hand reaches both ends of the task along every axis (within 2 cm) and stays inside the walls.
    wl, wh = ws.walls_m()
    assert np.all(p.min(axis=0) < low + 0.02) and np.all(p.max(axis=0) > high - 0.02)
    assert np.all(p >= wl - 1e-12) and np.all(p <= wh + 1e-12)
    # Isometric holds: the robot does not move while holding; holds take a real share of the time.
    moving = np.linalg.norm(np.diff(p, axis=0), axis=1) > 0
    assert not np.any(moving & h[1:])
    assert 0.15 < h.mean() < 0.7
    assert proto.time_in["sweep"] > 60 and proto.time_in["hold"] > 45
    # Pushes of varied strength in both directions of every axis; smooth.
    mag = np.linalg.norm(f, axis=1)
    assert mag.max() > 30 and mag.max() < ParticipantConfig().force_max_n * 1.35 and np.percentile(mag, 10) < 8
    assert np.all(f[h].max(axis=0) > 15) and np.all(f[h].min(axis=0) < -15)
    assert np.abs(np.diff(f, axis=0)).max() < 6.0


def test_protocol_roams_and_varies_with_seed() -> None:
    p0, f0, _, proto = _kinematic_run(60.0, seed=3, roam_probability=1.0)
    p1, _, _, _ = _kinematic_run(20.0, seed=4)
    assert proto.time_in["roam"] > 10
    assert np.abs(np.diff(f0, axis=0)).max() < 6.0  # no jump into or out of roaming
    assert not np.allclose(p0[:2000], p1)
    again, _, _, _ = _kinematic_run(20.0, seed=4)
    np.testing.assert_array_equal(again, p1)


def test_session_starts_at_the_task_start_and_records_the_protocol() -> None:
    person = Participant(2)
    rec = person.simulate_session(2.0, 1)
    assert rec.meta["protocol"] == "workstation"
    assert rec.meta["workstation"]["start_m"] == pytest.approx(list(person.workstation().start_m))
    hp = rec.meta["hand_position_m"]
    np.testing.assert_allclose(hp["min"], hp["min"])  # present and numeric
    assert abs(hp["p50"][0] - person.workstation().start_m[0]) < 0.05
    free = person.simulate_session(2.0, 1, protocol="free_guiding")
    assert free.meta["protocol"] == "free_guiding" and free.meta["workstation"] is None
    assert not np.allclose(free.angles, rec.angles)


def test_bad_protocol_and_workstation_fields_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="protocol"):
        Participant(0).simulate_session(1.0, 0, protocol="dance")
    ok = Workstation.peg_in_hole((0.5, 0.0, 0.3))
    cases = {
        "start_m": {"start_m": (0.0, float("nan"), 0.0)},
        "insert_depth_m": {"insert_depth_m": -0.01},
        "margin_m": {"margin_m": -1.0},
        "admittance_damping_n_s_m": {"admittance_damping_n_s_m": 0.0},
        "hold_s": {"hold_s": (0.0, 1.0)},
        "roam_s": {"roam_s": (3.0, 1.0)},
        "roam_probability": {"roam_probability": 1.5},
        "sweep_timeout_s": {"sweep_timeout_s": 0.0},
        "gentle_push_n": {"gentle_push_n": 0.0},
    }
    from dataclasses import replace

    for field, kw in cases.items():
        with pytest.raises(ValueError, match=field):
            replace(ok, **kw)
    with pytest.raises(ValueError, match="damping"):
        AdmittanceRobot(ParticipantConfig(), damping_n_s_m=-1.0)
