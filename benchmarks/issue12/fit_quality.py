"""Errors of saved force models on their own calibration session (issue 12, myoArm diagnosis).

Usage: ``.venv/bin/python benchmarks/issue12/fit_quality.py MODEL CALIB.npz [Q1,Q2,Q3,Q4] [MODEL CALIB ...]``.
Per model: mean absolute error (N) on the training part (first 85 %) and on the validation tail of
the recording it was fitted on, and, with a posture Q (deg, the recording's four angles), the mean
error (bias) and MAE of the samples within 6 deg of Q, all and with |F| < 10 N.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from myocollab.data.io import read_recording
from myocollab.force import load_model


def main() -> None:
    torch.set_num_threads(1)
    args = sys.argv[1:]
    while args:
        mp, rp = args[0], args[1]
        q = None
        args = args[2:]
        if args and "," in args[0]:
            q = np.array([float(v) for v in args[0].split(",")])
            args = args[1:]
        m = load_model(mp)
        rec = read_recording(rp)
        mi = m.normalised_inputs(rec, need_force=True)[0]
        truth = mi.force
        assert truth is not None
        err = m.predict(rec).force - truth
        ntr = int(0.85 * len(truth))
        print(f"{mp}: train part MAE {np.abs(err[:ntr]).mean(0).round(2)} N, validation tail MAE "
              f"{np.abs(err[ntr:]).mean(0).round(2)} N, force std {truth.std(0).round(1)} N")
        if q is not None:
            q_dec = read_recording(rp).angles
            assert q_dec is not None
            step = int(round(rec.fs_hz / m.spec_.feature_config.model_rate_hz))
            ang = q_dec[step - 1 :: step][: len(truth)]
            near = np.linalg.norm(ang - q, axis=1) < 6.0
            small = near & (np.linalg.norm(truth, axis=1) < 10.0)
            print(f"   within 6 deg of {q.tolist()}: n={near.sum()} bias {err[near].mean(0).round(2)} MAE "
                  f"{np.abs(err[near]).mean(0).round(2)}; |F| < 10 N: n={small.sum()} bias {err[small].mean(0).round(2)}")


if __name__ == "__main__":
    main()
