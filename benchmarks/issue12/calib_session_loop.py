"""ADC on the estimated path after calibrating on another session of the same myoArm participant.

Usage: ``.venv/bin/python benchmarks/issue12/calib_session_loop.py ARM SESSION OUT_DIR [--trials 30]``.

What ``myocollab assembly compare --force-path estimated --arm ARM --trials 30 --controllers ADC
--train-budget smoke`` runs (participant 1, the 600 s workstation calibration, AGA-TGNN seed 0,
training seed 0), except that the calibration session is ``SESSION`` instead of
``experiments.calibration.CALIBRATION_SESSION`` (1). The trials stay on the rig's session 1, and
a session is also an electrode placement (``Rig.session``), so another SESSION is a transfer
across placements without re-referencing: it does not hold the electrodes fixed (see
docs/results/force_estimated_path.md, "Six or eight electrodes on the myoArm").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from myocollab.cli._common import seed_everything
from myocollab.experiments.assembly_compare import run_assembly_compare
from myocollab.experiments.calibration import calibrate_participant
from myocollab.experiments.force_ensemble import ensemble_factory
from myocollab.rig import Rig


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("arm")
    ap.add_argument("session", type=int)
    ap.add_argument("out", type=Path)
    ap.add_argument("--trials", type=int, default=30)
    a = ap.parse_args()
    seed_everything(0)  # as the CLI does (--seed 0), before the calibration
    torch.set_num_threads(1)
    rig = Rig.build(arm=a.arm)
    cal = calibrate_participant(1, a.out / "calibration" / "participant_1", arm=a.arm, session=a.session)
    print(f"calibrated (session {a.session}) in {cal.simulate_s:.0f} s + {cal.train_s:.0f} s; "
          f"{100 * cal.coverage['angles']['outside_any']:.1f} % of the task's postures outside", flush=True)
    res = run_assembly_compare(a.out, trials=a.trials, participants=1, budget="smoke", seed=0, include=["ADC"],
                               force_source_factories=[ensemble_factory([cal.model_dir], fs_hz=rig.timing.emg_fs_hz)],
                               arm=a.arm, rig=rig)
    print((a.out / "assembly_compare.md").read_text())
    print(f"wall {res['wall_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
