"""Time of one FOS / ridge streaming model step: the quadratic form against candidate by candidate.

Usage: ``OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/issue12/poly_step_time.py [OUT]``
(default ``docs/results/poly_step_time.md``; a few seconds). Fits ``ridge`` (every candidate: 496
for 6 EMG + 4 angles at 3 lags) and ``fos`` (its default settings) on the tests' synthetic 6 s
recording, then times ``step_normalised`` (``c0 + W b + b^T Q b`` in the 30 base terms,
``CandidateSet.quadratic_form``) and ``step_by_candidate`` (the reference) on one history: min and
median of 7 repeats of n calls (``_common.per_call_us``, after its warm-up). Also prints the
largest difference of the two steps over 1 s of steps. Machine load (``uptime``) is written beside the numbers.
"""

from __future__ import annotations

import os
import sys
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "force"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from _common import per_call_us  # noqa: E402
from force_testdata import small_feature_config, synthetic_recording  # noqa: E402

from myocollab.atomic import write_text_atomic  # noqa: E402
from myocollab.force import make_estimator  # noqa: E402


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/results/poly_step_time.md")
    rows = []
    for name in ("ridge", "fos"):
        est = make_estimator(name, feature_config=small_feature_config()).fit([synthetic_recording(6, 0, n_angles=4)])
        _, e, a = est.normalised_inputs(synthetic_recording(1.0, 1, n_angles=4))
        h = est.history_len
        diff = max(float(np.max(np.abs(est.step_normalised(e[t - h + 1 : t + 1], a[t - h + 1 : t + 1], None)[0]
                                        - est.step_by_candidate(e[t - h + 1 : t + 1], a[t - h + 1 : t + 1], None)[0])))
                   for t in range(h - 1, e.shape[0]))
        eh, ah = e[:h], a[:h]
        for step, n in ((est.step_normalised, 500), (est.step_by_candidate, 20)):
            ts = sorted(per_call_us(partial(step, eh, ah, None), n, 7)[0])  # wall us per call
            rows.append(f"| {name} | {step.__name__} | {[len(s) for s in est.selected_]} | {ts[0]:.1f} | {ts[3]:.1f} | {diff:.1e} |")
    load = os.getloadavg()
    text = "\n".join([
        "# One FOS / ridge streaming model step (issue 12 review)",
        "",
        "Command: `OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/issue12/poly_step_time.py`",
        f"(load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}; shared machine, indicative).",
        "",
        "| model | step | terms per axis | min µs | median µs | max abs difference of the two steps (normalised) |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
    ])
    write_text_atomic(out, text)
    print(text)


if __name__ == "__main__":
    main()
