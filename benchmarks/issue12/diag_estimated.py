"""Per-cycle diagnosis of one controller on the estimated-force path (issue 12, myoArm).

Usage: ``.venv/bin/python benchmarks/issue12/diag_estimated.py MODEL ARM CONTROLLER TRIALS OUT.npz [PARTICIPANT [DEADBAND_N[:ONSET_N]]]``
(CONTROLLER: ``ADC`` or ``follower``; MODEL a model folder, several joined by ``+`` (a seed ensemble), or ``true``: the true-force path, with the participant's
signals recorded alongside so the same quantities are logged); PARTICIPANT defaults to 1. Runs evaluation trials ``EVAL_SEED_BASE + i`` as
``assembly compare`` does (``prepare_participant``, ``build_controller`` with the smoke budget)
and logs per control cycle: the operator's intended force (what the true-force path shows), the
force the participant's arm actually produced (mean over the cycle), the force-sensor reading,
the model's estimate (what the controller saw), the commanded velocity, the robot position, the
operator's phase/stage, ``in_reach`` and the sharing effort. Prints a per-trial summary: the
estimate's bias and error against the intended and the produced force, by operator stage.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from typing import Any

import numpy as np
import torch

from myocollab.control.evaluation import EVAL_SEED_BASE
from myocollab.control.registry import BUDGETS, BuildContext, build_controller
from myocollab.experiments.assembly_compare import ParticipantSetup, prepare_participant
from myocollab.experiments.force_ensemble import ensemble_factory
from myocollab.sim.assembly.follower import HumanFollower


def spied_env(setup: ParticipantSetup, pseed: int, arm: str, true_path: bool) -> tuple[Any, dict[str, Any]]:
    """The participant's assembly env and a dict whose ``"chunk"`` is the participant stream's last chunk.

    On the true-force path (``true_path``) the env is built with ``record_signals=True`` so the
    participant's stream exists and the arm's produced force is logged too; otherwise it is
    ``setup.env_factory("assembly")`` (the estimated path). The stream's ``step`` is wrapped to keep
    each returned chunk; nothing else changes.
    """
    if true_path:
        from myocollab.sim.assembly.env import CollabAssemblyEnv

        env = CollabAssemblyEnv(participant_seed=pseed, participant_arm=arm, criteria=setup.criteria, record_signals=True)
    else:
        env = setup.env_factory("assembly")
    stream = env._stream
    last: dict[str, Any] = {}
    orig = stream.step

    def spy(pos, f, n):  # type: ignore[no-untyped-def]
        ch = orig(pos, f, n)
        last["chunk"] = ch
        return ch

    stream.step = spy
    return env, last


def main() -> None:
    torch.set_num_threads(1)
    model, arm, ctl_name, trials, out = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5]
    pseed = int(sys.argv[6]) if len(sys.argv) > 6 else 1
    db = (sys.argv[7] if len(sys.argv) > 7 else "0").split(":")  # the controller through the descent deadband
    deadband_n, onset_n = float(db[0]), float(db[1]) if len(db) > 1 else 4.0
    fsf = None if model == "true" else ensemble_factory(model.split("+"), fs_hz=1000.0)  # A+B+C: a seed ensemble
    setup = prepare_participant(pseed, force_source_factory=fsf, arm=arm)
    if ctl_name == "follower":
        ctl = HumanFollower()
    else:
        ctx = BuildContext(setup.samples, setup.env_factory, BUDGETS["smoke"], 0, None, None, setup.reward)
        ctl, _ = build_controller(ctl_name, ctx)
    if deadband_n > 0:
        from myocollab.control.deadband import DeadbandController, DescentDeadband

        ctl = DeadbandController(ctl, DescentDeadband(deadband_n, down_n=onset_n))
    env, last = spied_env(setup, pseed, arm, true_path=fsf is None)
    logs = defaultdict(list)
    for i in range(trials):
        obs, _ = env.reset(seed=EVAL_SEED_BASE + i)
        ctl.reset()
        done = False
        info: dict[str, object] = {}
        while not done:
            v = ctl.act(obs[:3], obs[3:6])
            obs, _, term, trunc, info = env.step(v)
            ch = last["chunk"]
            logs["trial"].append(i)
            logs["f_intended"].append(info["true_force_n"])
            logs["f_produced"].append(ch.force_true_n.mean(axis=0))
            logs["f_measured"].append(ch.force_measured_n.mean(axis=0))
            logs["f_est"].append(obs[:3])
            logs["v_cmd"].append(info["velocity_cmd"])
            logs["pos"].append(info["position_m"])
            logs["stage"].append(str(info["stage"]))
            logs["phase"].append(str(info["phase"]))
            logs["in_reach"].append(bool(ch.in_reach))
            logs["effort"].append(float(ch.effort))
            logs["angles"].append(ch.angles_deg.mean(axis=0))
            done = bool(term or trunc)
        s = info["trial"]
        tr = np.asarray(logs["trial"]) == i
        fi, fp, fe = (np.asarray(logs[k])[tr] for k in ("f_intended", "f_produced", "f_est"))
        st = np.asarray(logs["stage"])[tr]
        print(f"trial {i}: success {s['success']} dur {s['duration_s']:.1f} err {s['assembly_error_mm']:.2f} mm "
              f"reason {s['safety_reason']} in_reach {np.mean(np.asarray(logs['in_reach'])[tr]):.2f} "
              f"effort max {np.max(np.asarray(logs['effort'])[tr]):.2f}")
        print(f"   produced-intended mean {np.round((fp - fi).mean(0), 2)} MAE {np.round(np.abs(fp - fi).mean(0), 2)}")
        print(f"   est-intended      mean {np.round((fe - fi).mean(0), 2)} MAE {np.round(np.abs(fe - fi).mean(0), 2)}")
        for stage in dict.fromkeys(st):
            m = st == stage
            vc = np.asarray(logs["v_cmd"])[tr][m]
            print(f"   stage {stage:>14} n={m.sum():4d}  intended {np.round(fi[m].mean(0), 2)}  est {np.round(fe[m].mean(0), 2)}"
                  f"  produced {np.round(fp[m].mean(0), 2)}  v_cmd mean {np.round(1e3 * vc.mean(0), 2)} mm/s"
                  f"  |v_cmd| {np.round(1e3 * np.abs(vc).mean(0), 2)} mm/s")
    np.savez(out, **{k: np.asarray(v) for k, v in logs.items()})


if __name__ == "__main__":
    main()
