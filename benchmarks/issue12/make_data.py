"""Recordings of the issue-12 measurements: calibration, held-out session and task trials.

Usage: ``.venv/bin/python benchmarks/issue12/make_data.py [ARM] [PARTICIPANT] [no-trials]`` ->
``runs/i12/<arm>_p<participant>/ws_s1_600s.npz`` (workstation calibration, session 1),
``ws_s2_120s.npz`` (held-out session 2) and ``task_trial_00..09.npz`` (reference follower,
true-force path, seeds 2 000 000 + i).
"""

from __future__ import annotations

import os
import sys
import time

from myocollab.data.io import write_recording
from myocollab.experiments.calibration import record_task_trials
from myocollab.sim.participant import Participant


def main() -> None:
    arm = sys.argv[1] if len(sys.argv) > 1 else "light"
    pseed = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    d = f"runs/i12/{arm}_p{pseed}"
    os.makedirs(d, exist_ok=True)
    t = time.time()
    p = Participant(pseed, arm=arm)
    write_recording(p.simulate_session(600, 1), f"{d}/ws_s1_600s.npz")
    print("calibration", time.time() - t, flush=True)
    write_recording(p.simulate_session(120, 2), f"{d}/ws_s2_120s.npz")
    print("held-out session", time.time() - t, flush=True)
    if len(sys.argv) > 3 and sys.argv[3] == "no-trials":
        return
    for i, r in enumerate(record_task_trials(pseed, 10, arm=arm)):
        write_recording(r, f"{d}/task_trial_{i:02d}.npz")
    print("trials", time.time() - t, flush=True)


if __name__ == "__main__":
    main()
