"""Where the environment's per-step overhead goes *in the control loop*: paired variants in one process.

``bench_env.py`` reports the env with the expert reward and the HumanFollower against the
physics-only loop (``AssemblyPhysics.step_cycle`` replaying the same commands). The difference,
~27 us per step, is not what the pieces cost in a micro-benchmark (~10 us): right after MuJoCo's
25 physics steps each piece runs from cold caches and predictors. This script measures each
piece *in the loop*, by removing it: every variant runs ``bench_env.run_case`` (one trial, the
variant's controller) with ``bench_env.PhysicsOnly.replay`` of the commands it sent, and reports

    overhead = (CPU of the env trial - CPU of the replay) / steps   [us per control step]

so a variant that changes the trajectory is still compared with the physics of its own commands.
Variants alternate trial by trial (the order flips every trial) in one process, so they see the
same load; medians and quartiles over ``--reps`` x 5 trials. The variants are text edits of
``CollabAssemblyEnv.step`` (exec'd into a subclass) or other controllers; they are for
measurement only, their outputs are not the environment's.

    OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/env_overhead_split.py --reps 4

Variants: ``full`` (the HumanFollower, as bench_env); ``const_controller`` (a controller returning
a copy of a constant velocity: the follower's cost is ``full`` minus this); with the constant
controller: ``no_info`` (info holds only ``velocity_cmd``), ``no_command`` (the command copied
without ``SafetyRule.command``), ``no_check_force`` (no ``SafetyRule.check_force``),
``no_world_kernel`` (the compiled world step not called), ``no_reward`` / ``no_operator`` (the
world kernel without the expert reward / the operator: bits of ``st[_WHAT]`` cleared);
``minimal_step`` (a step of only the safety rule's command, ``step_cycle``, an observation copy
and ``{"velocity_cmd": ...}``: the floor of any Python step around the physics).
"""

from __future__ import annotations

import argparse
import inspect
import os
import re
import statistics
import sys
import textwrap
from pathlib import Path
from typing import Any

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_env as be  # noqa: E402

import myocollab.sim.assembly.env as E  # noqa: E402
from myocollab.sim.assembly import AssemblyConfig, HumanFollower  # noqa: E402


class ConstController:
    """Returns a copy of a constant velocity (the cheapest controller with a fresh array)."""

    def __init__(self) -> None:
        self.v = np.array([0.01, 0.004, -0.002])

    def reset(self) -> None:
        pass

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        return self.v.copy()


class MinimalStepEnv(E.CollabAssemblyEnv):
    """The floor of a Python step around the physics: the safety rule's command, ``step_cycle``,
    an observation copy and an info dict with the command (what the loop needs), nothing else."""

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        v_cmd = self._v_cmd
        self.safety_rule.command(action, v_cmd)
        self.physics.step_cycle(v_cmd)
        self._k += 1
        return self._obs_buf.copy(), 0.0, False, self._k >= self._max_cycles, {"velocity_cmd": v_cmd.copy()}


def _cleared_class(clear: int) -> type:
    """A subclass of the environment whose ``reset`` clears the bits ``clear`` of ``st[_WHAT]``
    (the world kernel then skips the expert reward or the operator)."""

    def reset(self: Any, *args: Any, **kwargs: Any) -> Any:
        out = E.CollabAssemblyEnv.reset(self, *args, **kwargs)
        self._st[E._WHAT] = int(self._st[E._WHAT]) & ~clear
        return out

    return type("ClearedEnv", (E.CollabAssemblyEnv,), {"reset": reset})


def _variant_class(edits: list[tuple[str, str]]) -> type:
    """A subclass of the environment whose ``step`` is the current step's source with ``edits``."""
    src = textwrap.dedent(inspect.getsource(E.CollabAssemblyEnv.step))
    for old, new in edits:
        if src.count(old) != 1:
            raise SystemExit(f"env_overhead_split: the step's source no longer holds {old.strip()!r}; update the variant")
        src = src.replace(old, new)
    ns: dict[str, Any] = dict(vars(E))
    exec(compile(src, "<variant step>", "exec"), ns)  # noqa: S102 - a measurement variant of our own code
    return type("VariantEnv", (E.CollabAssemblyEnv,), {"step": ns["step"]})


def _edits() -> dict[str, list[tuple[str, str]]]:
    src = textwrap.dedent(inspect.getsource(E.CollabAssemblyEnv.step))
    m = re.search(r"    info: dict\[str, Any\] = \{\n.*?\n    \}\n", src, re.S)
    if m is None:
        raise SystemExit("env_overhead_split: the step's info dict was not found; update the variant")
    world = re.search(r"    code = self\._world_fn\(.*?\)\n", src, re.S)
    if world is None:
        raise SystemExit("env_overhead_split: the world kernel call was not found; update the variant")
    return {
        "no_info": [(m.group(0), '    info = {"velocity_cmd": v_cmd.copy()}\n')],
        "no_command": [("    flags = rule.command(action, v_cmd)\n", "    v_cmd[:] = action\n    flags = 0\n")],
        "no_check_force": [(
            "    finite = math.isfinite(rule.check_force(self._est, latch=self._stop_on_estimate and not safety and not success))\n",
            "    finite = True\n")],
        "no_world_kernel": [(world.group(0), "    code = 0\n")],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=4, help="rounds of 5 trials per variant")
    args = ap.parse_args()
    cfg = AssemblyConfig()
    plain = E.CollabAssemblyEnv
    variants: dict[str, tuple[Any, Any]] = {
        "full": (plain(force_path="true", config=cfg), HumanFollower()),
        "const_controller": (plain(force_path="true", config=cfg), ConstController()),
    }
    for name, edits in _edits().items():
        variants[name] = (_variant_class(edits)(force_path="true", config=cfg), ConstController())
    variants["no_reward"] = (_cleared_class(E._DO_REWARD)(force_path="true", config=cfg), ConstController())
    variants["no_operator"] = (_cleared_class(E._DO_OPERATOR)(force_path="true", config=cfg), ConstController())
    variants["minimal_step"] = (MinimalStepEnv(force_path="true", config=cfg), ConstController())
    ref = be.PhysicsOnly(cfg)

    def trial(env: Any, ctrl: Any, seed: int) -> float:
        """Overhead of one trial: (env CPU - replay CPU) / steps, us."""
        steps0, cpu0 = ref.steps, ref.cpu
        r = be.run_case(env, 1, ref.replay, controller=ctrl, first_seed=seed)
        return (1.0 / r["steps_per_s"] - (ref.cpu - cpu0) / (ref.steps - steps0)) * 1e6

    for env, ctrl in variants.values():
        trial(env, ctrl, 0)  # warm-up
    rows: dict[str, list[float]] = {k: [] for k in variants}
    load0 = os.getloadavg()[0]
    for rep in range(args.reps):
        for seed in range(5):
            names = list(variants)
            if (rep + seed) % 2:
                names.reverse()
            for k in names:
                rows[k].append(trial(*variants[k], seed))
    print(f"# env_overhead_split: --reps {args.reps}; load average {load0:.2f} -> {os.getloadavg()[0]:.2f}")
    print("| variant | overhead per step, median (us) | q1 | q3 | trials |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for k, r in rows.items():
        q = statistics.quantiles(r)
        print(f"| {k} | {statistics.median(r):.1f} | {q[0]:.1f} | {q[2]:.1f} | {len(r)} |")


if __name__ == "__main__":
    main()
