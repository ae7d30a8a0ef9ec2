"""Bit-for-bit check of the myoArm participant's default (paper's six electrodes) before/after a change.

Dumps a short simulated workstation session of myoArm participant 1 (EMG, angles, force), the
arm's crosstalk matrix and strengths, and one assembly trial's recorded signals on the
estimated-path stream (``CollabAssemblyEnv(record_signals=True, participant_arm="myoarm")``); a
second call compares two dumps exactly (``np.array_equal``) and exits non-zero on a difference.
Which code runs is whatever ``import myocollab`` finds, so the "before" dump comes from an old
tree on ``PYTHONPATH``::

    git archive --prefix=base/ HEAD | tar -x -C /tmp/x
    PYTHONPATH=/tmp/x/base/src .venv/bin/python benchmarks/issue12/myoarm_electrodes_equal.py dump /tmp/x/before.pkl
    .venv/bin/python benchmarks/issue12/myoarm_electrodes_equal.py dump /tmp/x/after.pkl
    .venv/bin/python benchmarks/issue12/myoarm_electrodes_equal.py compare /tmp/x/before.pkl /tmp/x/after.pkl
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np


def dump(arm: str = "myoarm") -> dict[str, Any]:
    """The arrays to compare (session, arm parameters, one trial's signals)."""
    from myocollab.sim.assembly.env import CollabAssemblyEnv
    from myocollab.sim.participant import Participant

    p = Participant(1, arm=arm)
    rec = p.simulate_session(8.0, session_seed=0)
    out: dict[str, Any] = {
        "session_emg": rec.emg, "session_angles": rec.angles, "session_force": rec.force,
        "emg_names": tuple(rec.emg_names), "crosstalk": np.asarray(p.arm.crosstalk()),
        "strength": np.asarray(p.arm.params.strength), "traits": repr(p.traits.summary()),
    }
    env = CollabAssemblyEnv(participant_seed=1, participant_arm=arm, record_signals=True)
    env.reset(seed=3)
    for _ in range(60):
        env.step(np.zeros(3, dtype=np.float32))
    tr = env.trial_recording()
    out.update(trial_emg=tr.emg, trial_angles=tr.angles, trial_force=tr.force)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out", type=Path)
    c = sub.add_parser("compare")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    a = ap.parse_args()
    if a.cmd == "dump":
        a.out.write_bytes(pickle.dumps(dump()))
        return 0
    b, f = pickle.loads(a.before.read_bytes()), pickle.loads(a.after.read_bytes())
    bad = [k for k in sorted(set(b) | set(f)) if k not in b or k not in f or not np.array_equal(
        np.asarray(b[k], dtype=object) if isinstance(b[k], str | tuple) else b[k],
        np.asarray(f[k], dtype=object) if isinstance(f[k], str | tuple) else f[k])]
    for k in sorted(b):
        shape = np.shape(b[k]) if not isinstance(b[k], str) else len(b[k])
        print(f"{k}: {'DIFFERS' if k in bad else 'identical'} {shape}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
