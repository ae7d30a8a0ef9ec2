"""Leader-follower demonstrations, the human follower, the CLI and the plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from myocollab.interfaces import Controller
from myocollab.sim.assembly import PHASES, AssemblyConfig
from myocollab.sim.assembly.demos import FollowerParams, HumanFollower, simulate_demos


def test_follower_is_a_controller_and_respects_limits() -> None:
    f = HumanFollower(FollowerParams(damping_n_s_m=500.0, tau_s=0.0, deadzone_n=0.5))
    assert isinstance(f, Controller)
    # tau = 0: v = v_max tanh((F - dz) / (D v_max)); hand value for F = 5.5 N
    v = f.act(np.array([5.5, -0.3, -100.0]), np.zeros(3))
    assert v[0] == pytest.approx(0.02 * np.tanh(5.0 / (500.0 * 0.02)))
    assert v[1] == 0.0  # inside the dead zone
    assert -0.02 <= v[2] < -0.0199
    assert np.all(f.act(np.array([np.nan, 1.0, 1.0]), np.zeros(3)) == 0.0)
    g = HumanFollower(FollowerParams(tau_s=0.15))
    first = g.act(np.array([10.0, 0, 0]), np.zeros(3))[0]
    for _ in range(40):
        last = g.act(np.array([10.0, 0, 0]), np.zeros(3))[0]
    assert 0 < first < 0.5 * last  # smoothed
    g.reset()
    assert g.act(np.zeros(3), np.zeros(3))[0] == 0.0
    with pytest.raises(ValueError, match="damping"):
        FollowerParams(damping_n_s_m=0.0)


@pytest.fixture(scope="module")
def demos() -> list:
    return simulate_demos(2, seed=11)


def test_demo_shapes_limits_and_phases(demos: list) -> None:
    assert [d.demo_id for d in demos] == ["0", "1"]
    for d in demos:
        n = d.n_samples
        assert d.force.shape == (n, 3) and d.velocity.shape == (n, 3)
        np.testing.assert_allclose(np.diff(d.t), 0.05)
        assert np.abs(d.velocity).max() <= 0.02 + 1e-12
        assert len(d.meta["phase"]) == n and set(d.meta["phase"]) == set(PHASES)
        assert d.meta["success"] and not d.meta["safety_stop"]
        # force and speed correlate on the main axes (Figure 6)
        for k in (0, 1):
            assert np.corrcoef(d.force[:, k], d.velocity[:, k])[0, 1] > 0.8


def test_demos_deterministic_and_seed_dependent(demos: list) -> None:
    again = simulate_demos(1, seed=11)[0]
    assert again.equals(demos[0])
    other = simulate_demos(1, seed=12)[0]
    assert not (other.n_samples == demos[0].n_samples and np.allclose(other.force, demos[0].force))
    with pytest.raises(ValueError, match="n must be"):
        simulate_demos(0)


def test_cli_demos_simulate_writes_readable_file(tmp_path: Path) -> None:
    from myocollab.cli import app
    from myocollab.data.demos import read_demos

    out = tmp_path / "demos.csv"
    fig = tmp_path / "fig6.png"
    res = CliRunner().invoke(app, ["demos", "simulate", "--n", "1", "--out", str(out), "--seed", "3", "--plot", str(fig)])
    assert res.exit_code == 0, res.output
    back = read_demos(out)
    assert len(back) == 1 and back[0].force.shape[1] == 3
    assert fig.stat().st_size > 10_000
    bad = CliRunner().invoke(app, ["demos", "simulate", "--n", "0", "--out", str(out)])
    assert bad.exit_code == 2
    bad = CliRunner().invoke(app, ["demos", "simulate", "--out", str(tmp_path / "x.txt")])
    assert bad.exit_code == 2


def test_plots(tmp_path: Path, demos: list, reward) -> None:
    from myocollab.report.assembly import phase_spans, plot_demo_phases, plot_trial
    from myocollab.sim.assembly.env import CollabAssemblyEnv

    spans = phase_spans(np.arange(6) * 0.05, ["accel", "accel", "rapid", "decel", "fine", "fine"])
    assert [s[0] for s in spans] == ["accel", "rapid", "decel", "fine"]
    assert spans[0][1:] == (0.0, pytest.approx(0.1)) and spans[-1][2] == pytest.approx(0.3)
    p = plot_demo_phases(demos[0], tmp_path / "f6.png")
    assert p.stat().st_size > 10_000
    bare = type(demos[0])(demos[0].t, demos[0].force, demos[0].velocity, meta={})
    with pytest.raises(ValueError, match="phase"):
        plot_demo_phases(bare, tmp_path / "x.png")
    env = CollabAssemblyEnv(reward=reward, config=AssemblyConfig(time_limit_s=3.0))
    env.reset(seed=0)
    for _ in range(60):
        *_, term, trunc, _ = env.step(np.array([0.01, 0.01, 0.0]))
        if term or trunc:
            break
    rec = env.trial_record()
    assert plot_trial(rec, tmp_path / "t.png").stat().st_size > 10_000
    assert plot_trial(rec.to_dict(), tmp_path / "t2.pdf").exists()


def test_cli_demos_plot(tmp_path: Path, demos: list) -> None:
    from myocollab.cli import app
    from myocollab.data.demos import write_demos

    h5 = tmp_path / "d.npz"
    write_demos(demos, h5)
    fig = tmp_path / "f.png"
    res = CliRunner().invoke(app, ["demos", "plot", str(h5), "--out", str(fig), "--demo", "1", "--axis", "x"])
    assert res.exit_code == 0, res.output
    assert fig.stat().st_size > 10_000
    csv = tmp_path / "d.csv"
    write_demos(demos, csv)
    for args in (
        [str(csv), "--out", str(fig)],  # CSV keeps no phase labels
        [str(h5), "--out", str(fig), "--demo", "5"],
        [str(h5), "--out", str(fig), "--axis", "w"],
        [str(tmp_path / "missing.npz"), "--out", str(fig)],
    ):
        bad = CliRunner().invoke(app, ["demos", "plot", *args])
        assert bad.exit_code == 2, args
