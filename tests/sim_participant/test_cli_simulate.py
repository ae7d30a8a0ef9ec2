"""`myocollab simulate participant`: writes readable files, refuses bad options cleanly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.io import read_recording
from myocollab.sim.participant import Participant

runner = CliRunner()


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_simulate_participant_writes_a_recording_that_reads_back(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"p{suffix}"
    res = runner.invoke(app, ["simulate", "participant", "--seed", "4", "--seconds", "1.5", "--session", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    rec = read_recording(out)
    assert rec.n_samples == 1500 and rec.emg.shape == (1500, 6) and rec.angles.shape == (1500, 4)
    assert rec.meta["seeds"] == {"participant": 4, "session": 2} and rec.meta["source"] == "simulated"
    direct = Participant(4).simulate_session(1.5, 2)
    np.testing.assert_allclose(rec.emg, direct.emg, atol=1e-9)
    np.testing.assert_allclose(rec.force, direct.force, atol=1e-9)


def test_simulate_participant_draws_an_overview(tmp_path: Path) -> None:
    out, fig = tmp_path / "p.npz", tmp_path / "p.png"
    res = runner.invoke(
        app, ["simulate", "participant", "--seed", "0", "--seconds", "1", "--out", str(out), "--plot", str(fig)]
    )
    assert res.exit_code == 0, res.output
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and fig.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--seconds", "1", "--out", "x.txt"], "unknown extension"),
        (["--seconds", "0", "--out", "x.csv"], "--seconds"),
        (["--seconds", "1", "--out", "x.csv", "--arm", "wooden"], "--arm"),
        (["--seconds", "1", "--out", "x.csv", "--fs", "1234"], "whole multiple"),
        (["--seconds", "1", "--out", "x.csv", "--session", "-1"], "--session"),
        (["--seconds", "1", "--out", "x.csv", "--plot", "x.jpg"], "--plot"),
    ],
)
def test_simulate_participant_rejects_bad_options(tmp_path: Path, args: list[str], message: str) -> None:
    args = [a if not a.startswith("x.") else str(tmp_path / a) for a in args]
    res = runner.invoke(app, ["simulate", "participant", "--seed", "1", *args])
    assert res.exit_code == 2
    assert message in " ".join(res.output.split())
    assert not any(tmp_path.iterdir())  # nothing half-written


def test_simulate_participant_protocol_option(tmp_path: Path) -> None:
    out = tmp_path / "free.npz"
    res = runner.invoke(app, ["simulate", "participant", "--seed", "4", "--seconds", "1", "--out", str(out),
                              "--protocol", "free_guiding"])
    assert res.exit_code == 0, res.output
    assert read_recording(out).meta["protocol"] == "free_guiding"
    bad = runner.invoke(app, ["simulate", "participant", "--seed", "4", "--seconds", "1", "--out",
                              str(tmp_path / "x.npz"), "--protocol", "dance"])
    assert bad.exit_code != 0 and "--protocol" in bad.output and not (tmp_path / "x.npz").exists()
