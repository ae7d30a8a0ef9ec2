"""Per-cycle log of the proposed controller and ADC on the same estimated-path trials (issue 12).

Usage::

    .venv/bin/python benchmarks/issue12/diag_proposed.py PARTICIPANT MODEL POLICY_DIR TRIALS OUT.npz \
        [DEADBAND_N[:ONSET_N] [CONTROLLERS]]

``MODEL``: the participant's saved force model(s), several joined by ``+`` (a seed ensemble), or
``true`` (the true-force path); ``POLICY_DIR``: the proposed controller's saved policy, as
``assembly compare`` trained and wrote it (``OUT/participant_P/train_proposed/model``); ``TRIALS``: a
count N (trials 0..N-1) or a comma list of evaluation indices; ``CONTROLLERS``: default
``ADC,proposed``. Each trial runs as ``assembly compare`` evaluates it (``prepare_participant``,
``env.reset(seed=EVAL_SEED_BASE + i)``, ``controller.reset()``, the controller wrapped in the descent
deadband, ADC fitted to the same demonstrations). Per control cycle it logs: the operator's intended
force, the force the participant's arm produced (mean over the cycle), the estimate (the observation),
the force the wrapped controller saw after the deadband and its dF, the fuzzy sub-motion per axis of
that force (the classifier of the policy's config), the commanded velocity, the robot (peg) position,
the contact force (max over the cycle and its vector at the cycle's end), the operator's phase/stage.
It prints per trial the outcome (checked against ``--check JSON`` if given as the 8th argument) and
writes one ``.npz`` with a ``controller`` column. No package behaviour is changed.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict

import numpy as np
import torch
from diag_estimated import spied_env  # benchmarks/issue12 is on sys.path when a script runs

from myocollab.control.actor_critic import ImitationACController
from myocollab.control.deadband import DeadbandController, DescentDeadband
from myocollab.control.evaluation import EVAL_SEED_BASE
from myocollab.control.fuzzy import FuzzySubMotionClassifier
from myocollab.control.registry import BUDGETS, BuildContext, build_controller
from myocollab.experiments.assembly_compare import prepare_participant
from myocollab.experiments.force_ensemble import ensemble_factory


class Recorder:
    """Wraps the inner controller: keeps the (force, dforce) it was given (after the deadband)."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.g = np.zeros(3)
        self.dg = np.zeros(3)

    def reset(self) -> None:
        self.inner.reset()  # type: ignore[attr-defined]

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        self.g, self.dg = np.array(f, dtype=np.float64), np.array(df, dtype=np.float64)
        return np.asarray(self.inner.act(f, df))  # type: ignore[attr-defined]


def main() -> None:
    torch.set_num_threads(1)
    pseed, model, policy_dir, trials_arg, out = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5]
    db = (sys.argv[6] if len(sys.argv) > 6 else "3:2.5").split(":")
    names = (sys.argv[7] if len(sys.argv) > 7 else "ADC,proposed").split(",")
    check = json.loads(open(sys.argv[8]).read()) if len(sys.argv) > 8 else None
    trials = [int(t) for t in trials_arg.split(",")] if "," in trials_arg else list(range(int(trials_arg)))
    deadband = DescentDeadband(float(db[0]), down_n=float(db[1]) if len(db) > 1 else 4.0) if float(db[0]) > 0 else None
    fsf = None if model == "true" else ensemble_factory(model.split("+"), fs_hz=1000.0)
    setup = prepare_participant(pseed, force_source_factory=fsf, arm="light")
    policy = ImitationACController.load(policy_dir)
    cfg = policy.agent.config
    clf = FuzzySubMotionClassifier(cfg.force_max_n, cfg.dforce_max_n)
    ctx = BuildContext(setup.samples, setup.env_factory, BUDGETS["quick"], 0, None, None, setup.reward, setup.rig)
    inner = {"proposed": policy, "ADC": build_controller("ADC", ctx)[0]}
    env, last = spied_env(setup, pseed, "light", true_path=fsf is None)
    logs: dict[str, list[object]] = defaultdict(list)
    ref = None
    if check is not None:
        ref = {c: {r["trial"]: r for r in check["participants"][str(pseed)]["controllers"][c]["trials"]}
               for c in names if c in check["participants"][str(pseed)]["controllers"]}
    for name in names:
        rec = Recorder(inner[name])
        ctl = DeadbandController(rec, deadband) if deadband is not None else rec
        for i in trials:
            obs, _ = env.reset(seed=EVAL_SEED_BASE + i)
            ctl.reset()
            done = False
            info: dict[str, object] = {}
            while not done:
                v = np.asarray(ctl.act(obs[:3].copy(), obs[3:6].copy()), dtype=np.float64)
                f_est = obs[:3].copy()
                obs, _, term, trunc, info = env.step(v)
                ch = last["chunk"]
                logs["controller"].append(name)
                logs["trial"].append(i)
                logs["t_s"].append(float(info["t_s"]))  # type: ignore[arg-type]
                logs["f_intended"].append(np.asarray(info["true_force_n"]).copy())
                logs["f_produced"].append(ch.force_true_n.mean(axis=0))  # type: ignore[attr-defined]
                logs["f_est"].append(f_est)
                logs["f_seen"].append(rec.g.copy())
                logs["df_seen"].append(rec.dg.copy())
                logs["submotion"].append(clf.classify(rec.g, rec.dg))
                logs["v_cmd"].append(np.asarray(info["velocity_cmd"]).copy())
                logs["pos"].append(np.asarray(info["position_m"]).copy())
                logs["contact"].append(float(info["contact_force_n"]))  # type: ignore[arg-type]
                logs["contact_vec"].append(env.physics.contact_force_vector_n().copy())
                logs["insertion_mm"].append(float(info["insertion_mm"]))  # type: ignore[arg-type]
                logs["stage"].append(str(info["stage"]))
                logs["phase"].append(str(info["phase"]))
                done = bool(term or trunc)
            s = info["trial"]
            assert isinstance(s, dict)
            logs["summary"].append(json.dumps({"controller": name, "trial": i, **{k: s[k] for k in (
                "success", "safety_reason", "duration_s", "peak_contact_force_n")}}))
            mark = ""
            if ref is not None and name in ref:
                r = ref[name][i]
                same = (r["success"] == s["success"]) and (r["safety_reason"] == s["safety_reason"])
                mark = f"  JSON: success {r['success']} reason {r['safety_reason']} dur {r['duration_s']:.2f} -> " + (
                    "SAME" if same and abs(r["duration_s"] - s["duration_s"]) < 1e-6 else "DIFFERENT")
            print(f"{name:>8} trial {i:2d}: success {s['success']} reason {s['safety_reason']} "
                  f"dur {s['duration_s']:.2f} peak {s['peak_contact_force_n']:.1f} N{mark}", flush=True)
    arr = {k: np.asarray(v) for k, v in logs.items()}
    np.savez(out, **arr)


if __name__ == "__main__":
    main()
