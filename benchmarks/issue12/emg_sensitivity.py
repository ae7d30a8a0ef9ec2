"""How strongly the six electrodes see each hand-force axis, light arm vs myoArm (issue 12).

Usage: ``.venv/bin/python benchmarks/issue12/emg_sensitivity.py [PARTICIPANT]``. At the task's
start, midpoint and hole hand positions (the assembly environment's hand offset), the posture by
the arm's inverse kinematics and the noise-free muscle sharing of the participant stream
(co-contraction at its mean, no motor noise): the electrode drive ``mixing @ a(q, F)`` (6,) and
its central-difference derivative per newton of each force axis around ``F0``, reported as
``|d drive / dF_axis| / |drive(F0)|`` (1/N: relative change of the electrode signals per newton).
Prints a Markdown table.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.sim.assembly.physics import AssemblyPhysics
from myocollab.sim.participant import Participant

#: Operating points: at rest, a small alignment correction, a transfer push (N).
FORCES = ((0.0, 0.0, 0.0), (5.0, 0.0, -4.0), (25.0, 8.0, -5.0))


def main() -> None:
    pseed = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    phys = AssemblyPhysics(AssemblyConfig())
    phys.reset()
    start = phys.start_position_m
    print("| arm | hand at | posture q (deg) | F0 (N) | rel. drive change per N: x | y | z | muscles > 0.05 |")
    print("|---|---|---|---|---|---|---|---|")
    for arm in ("light", "myoarm"):
        person = Participant(pseed, arm=arm)
        s = person.stream(1, fs_hz=1000.0)
        off = np.asarray(person.workspace_center_m) - 0.5 * start
        for where, pos in (("start", start + off), ("midpoint", 0.5 * start + off), ("hole", off)):
            q = s.arm.inverse_kinematics(pos, s._q)

            def drive(f: np.ndarray, q: np.ndarray = q, s: Any = s) -> tuple[np.ndarray, np.ndarray]:
                a, _ = s._share(q, f, s.traits.cocontraction)
                return s.mixing @ a, a

            for f0 in FORCES:
                f = np.asarray(f0)
                d0, a0 = drive(f)
                jac = np.stack([(drive(f + h)[0] - drive(f - h)[0]) / 2.0 for h in np.eye(3)], axis=1)
                rel = np.linalg.norm(jac, axis=0) / np.linalg.norm(d0)
                print(f"| {arm} | {where} | {np.degrees(q).round(0).tolist()} | {list(f0)} | "
                      f"{rel[0]:.4f} | {rel[1]:.4f} | {rel[2]:.4f} | {int((a0 > 0.05).sum())}/{a0.size} |")


if __name__ == "__main__":
    main()
