"""Equality check for speed work on the simulated world: same draws, same numbers.

Runs the assembly environment (and the leader-follower demonstrations) on its paths (true force with the expert reward, with the
participant's signals recorded, extra observations and the achieved-velocity reward; the
pre-training mode; the EMG path with a stand-in ``ForceSource``; optionally the EMG path with a
saved force model) and a short simulated calibration session, and pickles everything they
produce: per step the observation, reward, flags and every entry of ``info``; per trial the
``TrialRecord`` traces and the recorded EMG / angles / force; the session's EMG / angles / force.
A second call compares two such dumps entry by entry (floats to ``--tol``, everything else
exactly) and exits non-zero on any difference.

Which code runs is whatever ``import myocollab`` finds (the script does not put ``src/`` on the
path), so the "before" dump comes from a copy of the old tree on ``PYTHONPATH``::

    git archive --prefix=base/ HEAD | tar -x -C /tmp/x
    PYTHONPATH=/tmp/x/base/src .venv/bin/python benchmarks/check_env_equal.py dump /tmp/x/before.pkl
    .venv/bin/python benchmarks/check_env_equal.py dump /tmp/x/after.pkl
    .venv/bin/python benchmarks/check_env_equal.py compare /tmp/x/before.pkl /tmp/x/after.pkl
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(1, str(Path(__file__).resolve().parent))  # _common (after PYTHONPATH / the install)


def _episode(env: Any, seed: int, ctrl: Any) -> dict[str, Any]:
    """One trial with ``ctrl``; every step's outputs, the trial record and recorded signals."""
    obs, info = env.reset(seed=seed)
    ctrl.reset()
    steps: list[Any] = [(obs, info)]
    for _ in range(env.config.max_cycles):
        obs, rew, term, trunc, info = env.step(ctrl.act(obs[:3], obs[3:6]))
        steps.append((obs, rew, term, trunc, info))
        if term or trunc:
            break
    out: dict[str, Any] = {"steps": steps, "record": env.trial_record().to_dict()}
    if env.record_signals:
        rec = env.trial_recording()
        out["signals"] = {"emg": rec.emg, "angles": rec.angles, "force": rec.force}
    return out


def dump(path: Path, model: Path | None) -> None:
    """Run every case and pickle the outputs to ``path``."""
    from _common import RmsForceSource

    from myocollab.sim.assembly.env import CollabAssemblyEnv
    from myocollab.sim.assembly.follower import HumanFollower
    from myocollab.sim.participant import Participant

    out: dict[str, Any] = {}
    f = HumanFollower
    for p in (0, 1, 3):
        env = CollabAssemblyEnv(force_path="true", participant_seed=p)
        out[f"true_reward_p{p}"] = [_episode(env, s, f()) for s in (0, 1)]
    env = CollabAssemblyEnv(force_path="true", participant_seed=2, record_signals=True, extra_obs=True,
                            reward_velocity="achieved")
    out["true_signals_extra_p2"] = [_episode(env, s, f()) for s in (0, 5)]
    env = CollabAssemblyEnv(force_path="true", participant_seed=4, mode="pretrain")
    out["pretrain_p4"] = [_episode(env, 3, f())]
    env = CollabAssemblyEnv(force_source=RmsForceSource(), force_path="estimated", participant_seed=1,
                            record_signals=True)
    out["emg_rms_p1"] = [_episode(env, s, f()) for s in (0, 1)]
    if model is not None:
        import torch

        from myocollab.force.io import load_model
        from myocollab.force.streaming import StreamingForceEstimator

        torch.set_num_threads(1)
        env = CollabAssemblyEnv(force_source=StreamingForceEstimator(load_model(model)), participant_seed=1,
                                record_signals=True)
        out["emg_model_p1"] = [_episode(env, s, f()) for s in (0, 1)]
    from myocollab.sim.assembly.demos import simulate_demos

    out["demos"] = [{"t": d.t, "force": d.force, "velocity": d.velocity, "meta": d.meta} for d in simulate_demos(3, seed=1)]
    rec = Participant(1).simulate_session(20.0, session_seed=2)
    out["session_p1"] = {"emg": rec.emg, "angles": rec.angles, "force": rec.force}
    rec = Participant(3).simulate_session(10.0, session_seed=0, protocol="free_guiding")
    out["session_free_p3"] = {"emg": rec.emg, "angles": rec.angles, "force": rec.force}
    path.write_bytes(pickle.dumps(out))
    print(f"wrote {path}: cases {sorted(out)}")


def _diff(a: Any, b: Any, where: str, tol: float, bad: list[str], worst: list[float]) -> None:
    """Record in ``bad`` every place where ``a`` and ``b`` differ (floats beyond ``tol``)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            bad.append(f"{where}: keys {sorted(set(a) ^ set(b))} differ")
        for k in set(a) & set(b):
            _diff(a[k], b[k], f"{where}.{k}", tol, bad, worst)
    elif isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            bad.append(f"{where}: length {len(a)} vs {len(b)}")
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            _diff(x, y, f"{where}[{i}]", tol, bad, worst)
    elif isinstance(a, np.ndarray | float | np.floating) or isinstance(b, np.ndarray | float | np.floating):
        x, y = np.asarray(a), np.asarray(b)
        if x.shape != y.shape or x.dtype.kind != y.dtype.kind:
            bad.append(f"{where}: shape/dtype {x.shape} {x.dtype} vs {y.shape} {y.dtype}")
            return
        if x.dtype.kind in "fc":
            same_nan = np.array_equal(np.isnan(x), np.isnan(y))
            d = float(np.max(np.abs(np.nan_to_num(x) - np.nan_to_num(y)), initial=0.0))
            worst[0] = max(worst[0], d)
            if not same_nan or not d <= tol:
                bad.append(f"{where}: max |diff| {d:.3e}")
        elif not np.array_equal(x, y):
            bad.append(f"{where}: {a!r} vs {b!r}")
    elif type(a) is not type(b) and not (isinstance(a, int) and isinstance(b, int)):
        bad.append(f"{where}: type {type(a).__name__} vs {type(b).__name__}")
    elif a != b and not (isinstance(a, float) and math.isnan(a) and math.isnan(b)):
        bad.append(f"{where}: {a!r} vs {b!r}")


def compare(before: Path, after: Path, tol: float) -> int:
    """Compare two dumps; print the verdict; 0 when equal to ``tol``."""
    a, b = pickle.loads(before.read_bytes()), pickle.loads(after.read_bytes())
    bad: list[str] = []
    worst = [0.0]
    _diff(a, b, "", tol, bad, worst)
    steps = sum(len(ep.get("steps", ())) for v in a.values() if isinstance(v, list) for ep in v)
    print(f"cases {sorted(a)}; {steps} env steps compared; largest float difference {worst[0]:.3e} (tol {tol:g})")
    for line in bad[:40]:
        print("  DIFF", line)
    print("EQUAL" if not bad else f"DIFFERENT ({len(bad)} places)")
    return 0 if not bad else 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump", help="run the cases and pickle their outputs")
    d.add_argument("out", type=Path)
    d.add_argument("--model", type=Path, default=None, help="saved force model for the EMG path with a trained estimator")
    c = sub.add_parser("compare", help="compare two dumps")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    c.add_argument("--tol", type=float, default=1e-9)
    args = ap.parse_args()
    if args.cmd == "dump":
        dump(args.out, args.model)
    else:
        raise SystemExit(compare(args.before, args.after, args.tol))


if __name__ == "__main__":
    main()
