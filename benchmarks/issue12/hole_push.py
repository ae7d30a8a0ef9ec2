"""Calibration coverage of the insertion push, and the model's bias there (issue 12, Table 5 diagnosis).

Usage: ``.venv/bin/python benchmarks/issue12/hole_push.py PSEED CALIB.npz [MODEL] [PSEED CALIB [MODEL] ...]``.
Per participant: the insertion posture (inverse kinematics of the hole, 7.5 mm below it), the
calibration samples (at the model rate) within 6 deg of it, those of them that are an insertion
push (z < -5 N, lateral |F_xy| < 3 N), the same over the whole session, and - with a MODEL - the
model's mean error (estimate - recorded force, N) on the near-hole samples and on the
insertion pushes among them.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from myocollab.data.io import read_recording
from myocollab.force import load_model
from myocollab.sim.participant import Participant

NEAR_DEG = 6.0


def insertion_stats(pseed: int, calib: str, model: str | None = None) -> dict[str, object]:
    """Insertion posture, near-hole sample and insertion-push counts (100 Hz samples) and the model's biases."""
    person = Participant(pseed)
    ws = person.workstation()
    q = np.degrees(person.arm.inverse_kinematics(np.add(ws.hole_m, (0.0, 0.0, -0.0075))))
    rec = read_recording(calib)
    assert rec.angles is not None and rec.force is not None
    step = 10
    ang = rec.angles[step - 1 :: step]
    f = rec.force[step - 1 :: step]
    near = np.linalg.norm(ang - q, axis=1) < NEAR_DEG
    push = (f[:, 2] < -5.0) & (np.linalg.norm(f[:, :2], axis=1) < 3.0)
    out: dict[str, object] = {"posture_deg": q.round(1).tolist(), "near": int(near.sum()),
                              "near_fraction": float(near.mean()), "pushes_near": int((near & push).sum()),
                              "pushes_anywhere": int(push.sum())}
    if model:
        est = load_model(model)
        mi = est.normalised_inputs(rec, need_force=True)[0]
        assert mi.force is not None
        err = est.predict(rec).force - mi.force
        n = min(len(err), len(near))
        nr, pu = near[:n], (near & push)[:n]
        out["bias_near_n"] = err[:n][nr].mean(0).round(2).tolist()
        out["bias_pushes_near_n"] = err[:n][pu].mean(0).round(2).tolist() if pu.any() else None
    return out


def main() -> None:
    torch.set_num_threads(1)
    args = sys.argv[1:]
    while args:
        pseed, calib = int(args[0]), args[1]
        model = args[2] if len(args) > 2 and not args[2].isdigit() else None
        args = args[3:] if model else args[2:]
        print(f"participant {pseed} ({calib}): {insertion_stats(pseed, calib, model)}", flush=True)


if __name__ == "__main__":
    main()
