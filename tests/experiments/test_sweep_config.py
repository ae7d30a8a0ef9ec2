"""Sweep config: parsing into a frozen spec, expansion into cells, and every refusal naming its field."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import Any

import pytest

from myocollab.sweep.cells import expand_cells
from myocollab.sweep.config import SweepConfigError, load_sweep_config, parse_sweep_config
from myocollab.sweep.executors import ExecutorError, RayExecutor, check_ray_address, make_executor

REPO = Path(__file__).resolve().parents[2]

BASE: dict[str, Any] = {
    "sweep": {"name": "t", "seeds": [0, 1]},
    "participants": [{"seeds": [1, 2]}, {"seed": 3, "protocol": "free_guiding"}],
    "sessions": {"calibration_s": 10.0, "test_s": 5.0},
    "force": {"models": ["fos", "lstm"], "epochs": 2, "hyperparameters": {"lstm": {"hidden_size": 8}}},
    "control": {"controllers": ["ADC", "GPRIL"], "force_paths": ["true", "estimated"], "force_model": "lstm",
                "budget": "smoke", "trials": 2},
}


def _doc(**edits: Any) -> dict[str, Any]:
    """BASE with ``edits``: ``{"force.models": [...]}``-style dotted keys; value None deletes."""
    doc = copy.deepcopy(BASE)
    for dotted, value in edits.items():
        *path, last = dotted.split(".")
        node = doc
        for p in path:
            node = node[int(p)] if isinstance(node, list) else node[p]
        if value is None:
            del node[last]
        else:
            node[last] = value
    return doc


def test_spec_is_frozen_and_normalised() -> None:
    spec = parse_sweep_config(BASE, "t.toml")
    assert spec.seeds == (0, 1)
    assert [p.label for p in spec.participants] == ["p1", "p2", "p3-free_guiding"]
    assert spec.force is not None and spec.force.hp("lstm") == {"hidden_size": 8} and spec.force.hp("fos") == {}
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.name = "other"  # type: ignore[misc]
    assert spec.to_dict()["control"]["force_paths"] == ["true", "estimated"]


def test_expansion_counts_keys_and_dependencies() -> None:
    spec = parse_sweep_config(BASE, "t.toml")
    cells = expand_cells(spec)
    kinds = [c.kind for c in cells]
    # per participant: 1 recordings, FOS once (deterministic) + LSTM x 2 seeds, 2 controllers x 2 paths x 2 seeds
    assert kinds.count("recordings") == 3
    assert kinds.count("force") == 3 * (1 + 2)
    assert kinds.count("controller") == 3 * 2 * 2 * 2
    ids = [c.id for c in cells]
    assert len(set(ids)) == len(ids) and len({c.key for c in cells}) == len(cells)
    seen: set[str] = set()
    for c in cells:  # upstream always before downstream
        assert all(uid in seen for _, uid in c.upstream)
        seen.add(c.id)
    est = next(c for c in cells if c.id == "ctrl/p2/ADC/estimated/s1")
    assert est.upstream == (("force_model", "force/p2/lstm/s1"),)
    # a key follows its inputs: another calibration length changes every cell below the recordings
    other = expand_cells(parse_sweep_config(_doc(**{"sessions.calibration_s": 11.0}), "t.toml"))
    changed = {c.id for c, o in zip(cells, other, strict=True) if c.key != o.key}
    assert "force/p1/lstm/s0" in changed and "ctrl/p1/ADC/estimated/s0" in changed
    assert "ctrl/p1/ADC/true/s0" not in changed  # the true-force path does not read the recordings
    assert expand_cells(parse_sweep_config(BASE, "t.toml")) == cells  # expansion is deterministic


@pytest.mark.parametrize(
    ("edits", "field"),
    [
        ({"force.modells": ["fos"]}, "force.modells"),
        ({"sweep.colour": "red"}, "sweep.colour"),
        ({"participants.0.age": 30}, "participants[0].age"),
        ({"extra": {}}, "extra"),
        ({"force.models": ["fos", "lstmm"]}, "force.models[1]"),
        ({"control.controllers": ["ADC", "PID"]}, "control.controllers[1]"),
        ({"control.force_paths": ["psychic"]}, "control.force_paths[0]"),
        ({"control.budget": "huge"}, "control.budget"),
        ({"participants.0.arm": "tentacle"}, "participants[0].arm"),
        ({"participants.1.protocol": "dance"}, "participants[1].protocol"),
        ({"sweep.seeds": []}, "sweep.seeds"),
        ({"participants": []}, "participants"),
        ({"participants.0.seeds": []}, "participants[0].seeds"),
        ({"force.models": []}, "force.models"),
        ({"control.controllers": []}, "control.controllers"),
        ({"control.force_paths": []}, "control.force_paths"),
        ({"sweep.seeds": [0, 0]}, "sweep.seeds"),
        ({"sweep.seeds": [-1]}, "sweep.seeds[0]"),
        ({"sessions.test_s": 0}, "sessions.test_s"),
        ({"force.epochs": 0}, "force.epochs"),
        ({"control.trials": "many"}, "control.trials"),
        ({"force.hyperparameters": {"lstm": {"hiden_size": 8}}}, "force.hyperparameters.lstm"),
        ({"force.hyperparameters": {"deep-lstm": {}}}, "force.hyperparameters.deep-lstm"),
        ({"control.force_model": "deep-lstm"}, "control.force_model"),
        ({"participants": [{"seed": 1}, {"seeds": [2, 1]}]}, "participants[1]"),
        ({"participants": [{"seed": 1, "seeds": [2]}]}, "participants[0]"),
        ({"sweep.seeds": None}, "sweep.seeds"),
    ],
)
def test_bad_config_names_the_field(edits: dict[str, Any], field: str) -> None:
    with pytest.raises(SweepConfigError) as err:
        parse_sweep_config(_doc(**edits), "bad.toml")
    assert f"field '{field}'" in str(err.value) and "bad.toml" in str(err.value)


def test_nothing_to_run_is_refused() -> None:
    with pytest.raises(SweepConfigError, match="nothing to run"):
        parse_sweep_config(_doc(force=None, control=None), "x.toml")


def test_toml_file_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(SweepConfigError, match="cannot read"):
        load_sweep_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep\nseeds = [0]\n")
    with pytest.raises(SweepConfigError, match=r"bad\.toml: not valid TOML"):
        load_sweep_config(bad)


def test_shipped_example_config_is_valid() -> None:
    spec = load_sweep_config(REPO / "configs" / "sweep_small.toml")
    assert len(spec.participants) == 2 and len(spec.seeds) == 2
    assert spec.force is not None and set(spec.force.models) == {"fos", "lstm"}


def test_unreachable_or_malformed_ray_address_is_refused() -> None:
    import socket

    with socket.socket() as s:  # a port with nobody listening: bind, read the number, close
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ExecutorError, match=f"127.0.0.1:{port}"):
        check_ray_address(f"127.0.0.1:{port}", timeout_s=1.0)
    with pytest.raises(ExecutorError, match="HOST:PORT"):
        check_ray_address("nonsense")
    with pytest.raises(ExecutorError, match="needs --executor ray"):
        make_executor("local", ray_address="auto")
    with pytest.raises(ExecutorError, match="choose from"):
        make_executor("slurm")
    with pytest.raises(ExecutorError, match="--workers"):
        make_executor("local", workers=0)
    # the executor refuses at start(), before any cell: RayExecutor checks the address first
    with pytest.raises(ExecutorError, match=f"127.0.0.1:{port}"):
        RayExecutor(1, f"127.0.0.1:{port}").start()


def test_ray_auto_without_a_cluster_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("ray")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)  # (assumes no Ray cluster runs on this machine)
    with pytest.raises(ExecutorError, match="--ray-address auto: cannot connect"):
        RayExecutor(1, "auto").start()


def test_ray_missing_says_how_to_get_it(monkeypatch: pytest.MonkeyPatch) -> None:
    import builtins

    real_import = builtins.__import__

    def no_ray(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(ExecutorError, match=r"myocollab\[ray\]"):
        RayExecutor(1).start()
