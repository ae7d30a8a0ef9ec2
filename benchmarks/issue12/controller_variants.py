"""ADC and the proposed controller with their gain and damping changed, on the same trials (issue 12).

Usage::

    .venv/bin/python benchmarks/issue12/controller_variants.py PARTICIPANT MODEL POLICY_DIR TRIALS OUT.json \
        VARIANT[,VARIANT...] [DEADBAND_N:ONSET_N [ARM]]

Tests the diagnosis of "Why the proposed controller fails on the estimate where ADC does not"
(``docs/results/force_estimated_path.md``): whether ADC's lower lateral gain and its derivative
term (Eq. 28's ``k_d dF/dt``) are what keeps it inside the hole's clearance on the estimate.
``MODEL``: saved force model(s) joined by ``+`` (a seed ensemble) or ``true``; ``POLICY_DIR``: the
proposed controller's policy as ``assembly compare`` saved it. Each ``VARIANT`` is one of

* ``ADC`` — ADC as fitted to the demonstrations (the reproduction check);
* ``ADC:kp=S`` / ``ADC:kd=S`` / ``ADC:kp=S:kd=T`` — ADC with its proportional and/or derivative part
  scaled by S / T (``kd=0`` drops the derivative term);
* ``proposed`` — the saved policy;
* ``proposed+kd=S`` — the policy's command plus S times ADC's derivative term ``k_d(F) dF/dt``
  (what ``assembly compare --policy-damping S`` does: ``myocollab.control.damping.DampedController``).

Every variant sees the force through the same descent deadband (default 3 N at onset 2.5 N, as
``assembly compare --descent-deadband 3 --deadband-down 2.5``) and runs the trials as
``evaluate_controller`` does (``env.reset(seed=EVAL_SEED_BASE + i)``, ``controller.reset()``), so the
``ADC`` and ``proposed`` rows must equal ``assembly compare``'s. Writes per variant the successes, the
failures' stop reasons, per-trial success / time / duration and the mean comfort and smoothness. No package behaviour is changed.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from typing import Any

import numpy as np
import torch

from myocollab.atomic import write_text_atomic
from myocollab.control.actor_critic import ImitationACController
from myocollab.control.baselines import AdaptiveAdmittanceController
from myocollab.control.damping import DampedController
from myocollab.control.deadband import DeadbandController, DescentDeadband
from myocollab.control.evaluation import evaluate_controller
from myocollab.experiments.assembly_compare import prepare_participant
from myocollab.experiments.force_ensemble import ensemble_factory
from myocollab.rig import Rig
from myocollab.safety import sanitize_velocity


class Variant:
    """ADC with its parts scaled: ``(kp_scale * k_p F + kd_scale * k_d dF/dt) / 1000`` (Eq. 28), clamped."""

    def __init__(self, adc: AdaptiveAdmittanceController, kp_scale: float, kd_scale: float) -> None:
        self.adc, self.kp_scale, self.kd_scale = adc, kp_scale, kd_scale

    def reset(self) -> None:
        """Stateless."""

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        f = np.asarray(f, dtype=np.float64).reshape(3)
        df = np.asarray(df, dtype=np.float64).reshape(3)
        kp, kd = self.adc.gains(f)
        v = (self.kp_scale * kp * f + self.kd_scale * kd * df / self.adc.cycle_s) / 1000.0
        return sanitize_velocity(v).velocity_m_s


def build(spec: str, adc: AdaptiveAdmittanceController, policy_dir: str) -> Any:
    """The controller of one ``VARIANT`` string (module docstring)."""
    if spec == "ADC":
        return adc
    if spec == "proposed":
        return ImitationACController.load(policy_dir)
    if spec.startswith("proposed+kd="):
        return DampedController(ImitationACController.load(policy_dir), adc, float(spec.split("=", 1)[1]))
    if spec.startswith("ADC:"):
        opts = dict(kv.split("=") for kv in spec.split(":")[1:])
        bad = set(opts) - {"kp", "kd"}
        if bad:
            raise SystemExit(f"variant {spec!r}: unknown option(s) {sorted(bad)} (kp, kd)")
        return Variant(adc, float(opts.get("kp", 1.0)), float(opts.get("kd", 1.0)))
    raise SystemExit(f"unknown variant {spec!r} (ADC, ADC:kp=S:kd=T, proposed, proposed+kd=S)")


def main() -> None:
    torch.set_num_threads(1)
    if len(sys.argv) < 7:
        raise SystemExit(__doc__)
    pseed, model, policy_dir, trials, out = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5]
    specs = sys.argv[6].split(",")
    db = (sys.argv[7] if len(sys.argv) > 7 else "3:2.5").split(":")
    deadband = DescentDeadband(float(db[0]), down_n=float(db[1]))
    arm = sys.argv[8] if len(sys.argv) > 8 else "light"
    fs_hz = Rig.build(arm=arm).timing.emg_fs_hz
    fsf = None if model == "true" else ensemble_factory(model.split("+"), fs_hz=fs_hz)
    setup = prepare_participant(pseed, force_source_factory=fsf, arm=arm)
    adc = AdaptiveAdmittanceController.from_demonstrations(setup.samples)
    result: dict[str, Any] = {"participant": pseed, "arm": arm, "model": model, "policy": policy_dir, "trials": trials,
                              "deadband": deadband.to_dict(), "adc": adc.to_json(), "variants": {}}
    for spec in specs:
        ctl = DeadbandController(build(spec, adc, policy_dir), deadband)
        res, _ = evaluate_controller(spec, ctl, setup.env_factory, setup.criteria, trials)
        fails = Counter("timeout" if not r.safety_stop else (r.safety_reason or "stop") for r in res if not r.success)
        result["variants"][spec] = {"successes": sum(r.success for r in res), "failures": dict(fails),
                                    "success_by_trial": [bool(r.success) for r in res],
                                    "time_by_trial": [r.time_s for r in res],
                                    "duration_by_trial": [r.duration_s for r in res],
                                    "comfort_mean": float(np.mean([r.comfort for r in res])),
                                    "smoothness_mean": float(np.mean([r.smoothness for r in res]))}
        print(f"participant {pseed} {spec}: {sum(r.success for r in res)}/{trials} {dict(fails)} comfort "
              f"{result['variants'][spec]['comfort_mean']:.2f} smoothness {result['variants'][spec]['smoothness_mean']:.2f}",
              flush=True)
    write_text_atomic(out, json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
