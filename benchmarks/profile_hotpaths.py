"""Call-stack profiles (pyinstrument) of the three hot paths of issue 14.

* ``cycle``   - the online loop at a 1 ms cycle with an AGA-TGNN force model (3 training
  epochs; speed does not depend on accuracy), fuzzy classifier, ADC, safety, kinematic robot.
  Run on a :class:`~myocollab.runtime.clock.FakeClock` so that only computation is profiled.
* ``env``     - the assembly environment's ``step`` with the expert reward (true-force path),
  driven by the demonstration-fitted ADC.
* ``compare`` - the controller comparison's evaluation: ``run_trial`` for GPRIL (the quick
  budget's 200 samples per sub-motion model), ADC and the imitation actor (untrained; its
  per-cycle cost does not depend on its weights), a few trials each.

Each profile is written as text to ``docs/results/profile_<name>.txt`` with the command and
the machine load on top.

Run: ``nice -n 5 .venv/bin/python benchmarks/profile_hotpaths.py [cycle env compare] [--label before]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

from _common import profiled_loop, write_profile  # noqa: E402  (benchmarks/ is on sys.path when a script runs)

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "results"


def _profile(name: str, label: str, setup_note: str, fn: Callable[[], str]) -> None:
    write_profile(name, label, setup_note, fn, OUT, "profile_hotpaths.py")


def profile_cycle(label: str, cycles: int) -> None:
    from myocollab.runtime.clock import FakeClock

    loop = profiled_loop(FakeClock, 0.001)
    loop.run(n_cycles=200)  # warm-up (first model steps, caches)

    def work() -> str:
        loop.run(n_cycles=cycles)
        return f"{cycles} cycles of 1 ms (FakeClock)"

    _profile("cycle", label, "OnlineLoop, AGA-TGNN (3 epochs), fuzzy classifier, ADC, safety, KinematicRobot", work)


def profile_env(label: str, steps: int) -> None:
    from myocollab.control.baselines import AdaptiveAdmittanceController
    from myocollab.experiments.assembly_compare import prepare_participant

    setup = prepare_participant(1)
    env = setup.env_factory("assembly")
    adc = AdaptiveAdmittanceController.from_demonstrations(setup.samples)
    obs, _ = env.reset(seed=0)

    def work() -> str:
        nonlocal obs
        n = 0
        seed = 0
        while n < steps:
            obs, _, te, tr, _ = env.step(adc.act(obs[:3], obs[3:6]))
            n += 1
            if te or tr:
                seed += 1
                obs, _ = env.reset(seed=seed)
        return f"{steps} env steps (true-force path, expert reward on) driven by ADC"

    _profile("env", label, "CollabAssemblyEnv participant 1, ADC from the demonstrations", work)


def profile_compare(label: str, trials: int) -> None:
    from myocollab.control.actor_critic import ImitationACController, ImitationActorCritic
    from myocollab.control.baselines import AdaptiveAdmittanceController, GPRILController
    from myocollab.control.fuzzy import FuzzySubMotionClassifier
    from myocollab.control.train import ac_config_from_demos
    from myocollab.experiments.assembly_compare import BUDGETS, evaluate_controller, prepare_participant

    setup = prepare_participant(1)
    clf = FuzzySubMotionClassifier.from_forces(*setup.samples.pooled()[:2])
    ctrls = {
        "GPRIL": GPRILController(max_samples_per_model=BUDGETS["quick"].gpril_samples_per_model, random_state=0).fit(
            setup.samples, clf
        ),
        "ADC": AdaptiveAdmittanceController.from_demonstrations(setup.samples),
        "proposed": ImitationACController(ImitationActorCritic(ac_config_from_demos(setup.samples), 0)),
    }

    def work() -> str:
        for name, c in ctrls.items():
            evaluate_controller(name, c, setup.env_factory, setup.criteria, trials)
        return f"evaluate_controller x {trials} trials for {', '.join(ctrls)}"

    _profile(
        "compare", label, "participant 1; GPRIL quick budget (200 samples/model), ADC, untrained imitation actor", work
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("which", nargs="*", default=["cycle", "env", "compare"], help="cycle, env and/or compare")
    ap.add_argument("--label", default="", help="Suffix of the output file (e.g. before / after).")
    ap.add_argument("--cycles", type=int, default=5000)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--trials", type=int, default=3)
    args = ap.parse_args()
    bad = sorted(set(args.which) - {"cycle", "env", "compare"})
    if bad:
        ap.error(f"unknown profile(s) {bad}; choose from cycle, env, compare")
    for w in args.which:
        {"cycle": lambda: profile_cycle(args.label, args.cycles),
         "env": lambda: profile_env(args.label, args.steps),
         "compare": lambda: profile_compare(args.label, args.trials)}[w]()


if __name__ == "__main__":
    main()
