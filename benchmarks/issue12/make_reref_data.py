"""Recordings for choosing the session re-reference statistic on a participant other than the test one.

Usage: ``.venv/bin/python benchmarks/issue12/make_reref_data.py [PARTICIPANT] [ARM]`` ->
``runs/i12rr/<arm>_p<participant>/ws_s1_600s.npz`` (workstation calibration, session 1) and
``ws_s2_120s.npz``, ``ws_s3_120s.npz`` (two later sessions of the same protocol), plus
``true_gains.json``: the simulator's per-channel electrode gains of each session (the
``mixing`` row scale of :class:`ParticipantStream`), read only to check the estimator.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from myocollab.data.io import write_recording
from myocollab.sim.participant import Participant


def main() -> None:
    pseed = int(sys.argv[1]) if len(sys.argv) > 1 else 4
    arm = sys.argv[2] if len(sys.argv) > 2 else "light"
    d = f"runs/i12rr/{arm}_p{pseed}"
    os.makedirs(d, exist_ok=True)
    t = time.time()
    p = Participant(pseed, arm=arm)
    gains = {}
    for session, seconds in ((1, 600), (2, 120), (3, 120)):
        write_recording(p.simulate_session(seconds, session), f"{d}/ws_s{session}_{seconds}s.npz")
        st = p.stream(session)
        # the row scale of the mixing matrix relative to the crosstalk matrix = the session's electrode gain
        ct = np.asarray(st.arm.crosstalk(), dtype=np.float64)
        gains[f"s{session}"] = (np.linalg.norm(st.mixing, axis=1) / np.linalg.norm(ct, axis=1)).tolist()
        print(f"session {session}", time.time() - t, flush=True)
    with open(f"{d}/true_gains.json", "w") as fh:
        json.dump(gains, fh, indent=2)


if __name__ == "__main__":
    main()
