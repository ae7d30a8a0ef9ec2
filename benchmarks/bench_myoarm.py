"""Speed of the myoArm participant backend (and the light one for comparison).

Writes ``docs/results/myoarm_bench.json`` and ``docs/results/myoarm_bench.md``.

Run: ``.venv/bin/python benchmarks/bench_myoarm.py [--session-s 300] [--trials 2]``

Measured:
1. cold start: first ``MyoArm`` of the process (myo-sim compose + MuJoCo compile) and a
   further one (model cached);
2. one posture evaluation (``posture_terms`` on a slow random-walk path, every call a cache
   miss: Newton angle map + kinematics, tendons, transmission, two ``mj_fwdActuation``,
   ``mj_rne``, Jacobians), one inverse-kinematics call on the same path;
3. the participant's muscle-sharing solve (``sharing.MuscleSharing``) with M = 23 (myoArm)
   against M = 14 (light);
4. a free-guiding session at 1 kHz through ``Participant(seed, arm=...).simulate_session``;
5. the assembly loop: ``CollabAssembly-v0`` on the estimated-force path (participant ->
   EMG -> a trivial RMS ForceSource -> HumanFollower controller), ``participant_arm`` set to the
   backend; also the participant stream alone (one 50-sample ``step`` per control cycle).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from _common import RmsForceSource  # noqa: E402  (benchmarks/ is on sys.path when a script runs)

from myocollab.sim.participant import Participant  # noqa: E402
from myocollab.sim.participant.base import WORKSPACE_CENTER_M  # noqa: E402
from myocollab.sim.participant.sharing import MuscleSharing  # noqa: E402


def _timed(fn: Any) -> tuple[Any, float, float]:
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def bench_cold_start() -> dict[str, float]:
    from myocollab.sim.participant import myoarm

    myoarm._compiled.cache_clear()
    _, w1, c1 = _timed(lambda: myoarm.MyoArm(np.random.default_rng(0)))
    _, w2, c2 = _timed(lambda: myoarm.MyoArm(np.random.default_rng(1)))
    return {"first_wall_s": w1, "first_cpu_s": c1, "next_wall_s": w2, "next_cpu_s": c2}


def _path(n: int, rng: np.random.Generator) -> np.ndarray:
    """Hand positions of a slow guiding motion (0.2 mm per 10 ms sub-step) around the centre."""
    c = np.asarray(WORKSPACE_CENTER_M)
    steps = rng.normal(0.0, 2e-4, size=(n, 3))
    return c + np.clip(np.cumsum(steps, axis=0), -0.08, 0.08)


def bench_posture(n: int = 2000) -> dict[str, float]:
    from myocollab.sim.participant.myoarm import MyoArm

    arm = MyoArm(np.random.default_rng(0))
    hands = _path(n, np.random.default_rng(1))
    qs = []
    q = arm.nominal_q
    w, c = time.perf_counter(), time.process_time()
    for p in hands:
        q = arm.inverse_kinematics(p, q)
        qs.append(q)
    ik_w, ik_c = (time.perf_counter() - w) / n, (time.process_time() - c) / n
    arm2 = MyoArm(np.random.default_rng(0))  # fresh cache: every posture a miss
    arm2._ev._known.clear()
    w, c = time.perf_counter(), time.process_time()
    for q in qs:
        arm2.posture_terms(q)
    ev_w, ev_c = (time.perf_counter() - w) / n, (time.process_time() - c) / n
    return {
        "n": n,
        "ik_wall_us": ik_w * 1e6,
        "ik_cpu_us": ik_c * 1e6,
        "eval_wall_us": ev_w * 1e6,
        "eval_cpu_us": ev_c * 1e6,
        "evaluations": arm2.n_evaluations,
    }


def bench_sharing(n: int = 2000) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    rng = np.random.default_rng(0)
    for backend in ("light", "myoarm"):
        p = Participant(0, arm=backend)
        arm = p.arm
        q = arm.inverse_kinematics(p.workspace_center_m)
        terms = arm.posture_terms(q)  # type: ignore[attr-defined]
        m = len(arm.muscle_names)
        sharing = MuscleSharing(m, p.traits.a_min)
        forces = rng.normal(0.0, 15.0, size=(n, 3))
        # slowly varying demand (warm starts as in a session)
        forces = np.cumsum(forces * 0.05, axis=0)
        forces = np.clip(forces, -40, 40)
        w, c = time.perf_counter(), time.process_time()
        for f in forces:
            sharing.solve(*terms, f, 0.1)
        out[backend] = {
            "muscles": m,
            "solve_wall_us": (time.perf_counter() - w) / n * 1e6,
            "solve_cpu_us": (time.process_time() - c) / n * 1e6,
        }
    return out


def bench_session(seconds: float) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for backend in ("light", "myoarm"):
        p = Participant(1, arm=backend)
        rec, w, c = _timed(lambda p=p: p.simulate_session(seconds, 0, fs_hz=1000.0))
        out[backend] = {
            "session_s": seconds,
            "samples": rec.n_samples,
            "wall_s": w,
            "cpu_s": c,
            "realtime_factor": seconds / w,
            "warnings": len(rec.meta.get("warnings", [])),
        }
    return out


def bench_assembly(trials: int) -> dict[str, dict[str, float]]:
    from myocollab.sim.assembly import HumanFollower
    from myocollab.sim.assembly.env import CollabAssemblyEnv

    out: dict[str, dict[str, float]] = {}
    for backend in ("light", "myoarm"):
        env = CollabAssemblyEnv(force_source=RmsForceSource(), participant_seed=0, participant_arm=backend)
        ctrl = HumanFollower()
        steps, wall, cpu = 0, 0.0, 0.0
        for i in range(trials):
            obs, _ = env.reset(seed=i)
            ctrl.reset()
            w, c = time.perf_counter(), time.process_time()
            for _ in range(env.config.max_cycles):
                obs, _, term, trunc, _ = env.step(ctrl.act(obs[:3], obs[3:]))
                steps += 1
                if term or trunc:
                    break
            wall += time.perf_counter() - w
            cpu += time.process_time() - c
        # the participant stream alone, one control cycle (50 samples) per step
        p = Participant(0, arm=backend)
        s = p.stream(0)
        hands = _path(400, np.random.default_rng(2))
        f = np.array([10.0, -5.0, 5.0])
        w, c = time.perf_counter(), time.process_time()
        for h in hands:
            s.step(h, f, 50)
        sw, sc = time.perf_counter() - w, time.process_time() - c
        out[backend] = {
            "trials": trials,
            "control_steps": steps,
            "env_steps_per_s_wall": steps / wall,
            "env_steps_per_s_cpu": steps / cpu,
            "stream_steps_per_s_wall": len(hands) / sw,
            "stream_steps_per_s_cpu": len(hands) / sc,
        }
    return out


def workspace_feasibility(grid: int = 3) -> dict[str, Any]:
    """Activation needed for +-40 N along each axis on a grid over the shared workspace box.

    Uses a standalone bounded least squares (scipy ``lsq_linear``, tiny activation penalty) on
    the unscaled model, independent of the participant core's solver.
    """
    from scipy.optimize import lsq_linear

    from myocollab.sim.participant.base import WORKSPACE_HALF_EXTENT_M
    from myocollab.sim.participant.myoarm import MyoArm

    arm = MyoArm(None)
    c, h = np.asarray(WORKSPACE_CENTER_M), np.asarray(WORKSPACE_HALF_EXTENT_M)
    ticks = np.linspace(-1.0, 1.0, grid)
    rows = []
    for sx in ticks:
        for sy in ticks:
            for sz in ticks:
                target = c + h * np.array([sx, sy, sz])
                q = arm.inverse_kinematics(target)
                reach_mm = float(np.linalg.norm(arm.hand_position(q) - target) * 1e3)
                jac, r, fa, fp, g = arm.posture_terms(q)
                a_mat = r * fa
                worst_a, worst_res = 0.0, 0.0
                for axis in range(3):
                    for sign in (1.0, -1.0):
                        f = np.zeros(3)
                        f[axis] = 40.0 * sign
                        tau = g + jac.T @ f - r @ fp
                        sol = lsq_linear(
                            np.vstack([a_mat, 1e-3 * np.eye(a_mat.shape[1])]),
                            np.concatenate([tau, np.zeros(a_mat.shape[1])]),
                            bounds=(0.0, 1.0),
                        )
                        worst_a = max(worst_a, float(sol.x.max()))
                        worst_res = max(worst_res, float(np.abs(a_mat @ sol.x - tau).max()))
                i = int(np.argmax(fp))
                rows.append(
                    {
                        "offset_m": (h * np.array([sx, sy, sz])).round(3).tolist(),
                        "q_deg": np.degrees(q).round(1).tolist(),
                        "reach_error_mm": reach_mm,
                        "max_activation_40n": worst_a,
                        "max_torque_residual_nm": worst_res,
                        "max_passive_n": float(fp[i]),
                        "max_passive_muscle": arm.muscle_names[i],
                    }
                )
    return {"grid": grid, "rows": rows}


#: Backends of the observability analysis: the light arm, myoArm with the paper's six electrodes,
#: and myoArm with eight (the paper's six plus brachialis and the lateral triceps, issue 12).
OBSERVABILITY_BACKENDS: tuple[str, ...] = ("light", "myoarm", "myoarm+bra+trilat")


def observability(seconds: float = 120.0, seed: int = 1, protocol: str = "free_guiding") -> dict[str, Any]:
    """How much of the hand force the electrodes can explain at best, per backend.

    Runs the calibration ``protocol`` (``"free_guiding"`` around the workspace centre, or
    ``"workstation"``: guiding over the assembly task's workspace, as ``simulate_session`` does)
    through the participant stream and keeps, per 10 ms sub-step, the true activations of all
    muscles, the noise-free electrode drive ``crosstalk @ a`` (what the EMG envelope follows, before
    electrode noise and gain), the joint angles and the produced hand force. Fits ordinary least
    squares on the first half and reports R^2 per axis on the second half for feature sets of
    increasing richness. A linear fit is a floor on what a learned model can get from the same
    inputs, and the "all muscles" row shows what is lost by recording six. For a backend with more
    than six electrodes the rows of the paper's six are computed from the same session (its first
    six channels) beside the rows with every electrode, so the two differ only by the electrodes.
    """
    from myocollab.sim.participant.protocol import AdmittanceRobot, FreeGuidingProtocol, WorkstationProtocol

    out: dict[str, Any] = {}
    for backend in OBSERVABILITY_BACKENDS:
        p = Participant(seed, arm=backend)
        s = p.stream(0)
        proto: Any
        if protocol == "workstation":
            ws = p.workstation()
            proto = WorkstationProtocol(p.config, np.random.default_rng(seed), ws)
            low, high = ws.walls_m()
            robot = AdmittanceRobot(p.config, ws.admittance_damping_n_s_m, low, high)
            pos = np.asarray(ws.start_m, dtype=np.float64)
            s.reset(pos, trial=0)
        elif protocol == "free_guiding":
            proto = FreeGuidingProtocol(p.config, np.random.default_rng(seed))
            robot = AdmittanceRobot(p.config)
            pos = p.workspace_center_m
        else:
            raise ValueError(f"protocol must be free_guiding or workstation, got {protocol!r}")
        n_sub = int(round(seconds * p.config.share_rate_hz))
        chunk = p.config.samples_per_solve(1000.0)
        mix = np.asarray(p.arm.crosstalk())
        A, E, Q, F = [], [], [], []
        for k in range(n_sub):
            demand = proto.demand(k * chunk / 1000.0, pos)
            o = s.step(pos, demand, chunk)
            if not getattr(proto, "holding", False):
                pos = robot.move(o.hand_pos_m, o.force_measured_n.mean(axis=0), chunk / 1000.0)
            A.append(o.activation[-1])
            E.append(mix @ o.activation[-1])
            Q.append(o.q_rad)
            F.append(o.force_true_n[-1])
        a, e, q, f = (np.asarray(x) for x in (A, E, Q, F))
        rec = [list(p.arm.muscle_names).index(m) for m in getattr(p.arm, "recorded_model_muscles", p.arm.recorded_muscles)]
        sets = {
            "all muscle activations (M)": a,
            "recorded muscles' activations (6)": a[:, rec[:6]],
            "electrode drive crosstalk @ a (6)": e[:, :6],
            "electrode drive and angles (10)": np.hstack([e[:, :6], q]),
        }
        if len(rec) > 6:
            c = len(rec)
            sets[f"recorded muscles' activations, all electrodes ({c})"] = a[:, rec]
            sets[f"electrode drive crosstalk @ a, all electrodes ({c})"] = e
            sets[f"electrode drive and angles, all electrodes ({c + 4})"] = np.hstack([e, q])
        half = len(f) // 2
        res: dict[str, list[float]] = {}
        for name, x in sets.items():
            X = np.hstack([np.ones((len(x), 1)), x])
            w = np.linalg.lstsq(X[:half], f[:half], rcond=None)[0]
            pred = X[half:] @ w
            ss_res = ((f[half:] - pred) ** 2).sum(axis=0)
            ss_tot = ((f[half:] - f[half:].mean(axis=0)) ** 2).sum(axis=0)
            res[name] = (1.0 - ss_res / ss_tot).round(3).tolist()
        out[backend] = {"muscles": len(p.arm.muscle_names), "electrodes": len(rec), "r2_test_half": res}
    return {"seconds": seconds, "seed": seed, "protocol": protocol, "backends": out}


def moment_arm_figure(path: Path) -> dict[str, Any]:
    """Figure: MuJoCo moment arms of the main muscles along elbow flexion and shoulder flexion.

    Elbow sweep 5-125 deg at the nominal shoulder posture; shoulder-flexion sweep 20-90 deg
    (abduction and rotation of the nominal posture, elbow 90 deg). Values in mm, recording
    coordinates (positive = flexion).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from myocollab.sim.participant.myoarm import MYOARM_MUSCLES, MyoArm

    arm = MyoArm(None)
    q0 = arm.nominal_q.copy()
    elbow_deg = np.linspace(5, 125, 25)  # model range 0-130 deg
    flex_deg = np.linspace(20, 90, 15)
    elbow_muscles = ("BIClong", "BICshort", "BRA", "BRD", "TRIlong", "TRIlat", "ANC")
    shoulder_muscles = ("DELT1", "DELT3", "PECM1", "PECM3", "LAT2", "TMAJ", "BIClong", "TRIlong")
    r_el = np.array([arm.moment_arms(np.r_[np.radians(e), q0[1:]])[0] for e in elbow_deg]) * 1e3
    r_sh = []
    for f in flex_deg:
        q = q0.copy()
        q[2] = np.radians(f)
        r_sh.append(arm.moment_arms(q)[2] * 1e3)
    r_sh_a = np.array(r_sh)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for name in elbow_muscles:
        axes[0].plot(elbow_deg, r_el[:, MYOARM_MUSCLES.index(name)], label=name)
    axes[0].set(xlabel="elbow flexion (deg)", ylabel="elbow moment arm (mm, + = flexion)", title="Elbow")
    for name in shoulder_muscles:
        axes[1].plot(flex_deg, r_sh_a[:, MYOARM_MUSCLES.index(name)], label=name)
    axes[1].set(
        xlabel="shoulder flexion (deg)",
        ylabel="shoulder-flexion moment arm (mm)",
        title=f"Shoulder (abduction {np.degrees(q0[1]):.0f} deg, rotation {np.degrees(q0[3]):.0f} deg)",
    )
    for ax in axes:
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
    fig.suptitle("myoArm (MoBL-ARMS) moment arms from MuJoCo, projected onto the recording's angles")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    i_bic, i_brd = MYOARM_MUSCLES.index("BIClong"), MYOARM_MUSCLES.index("BRD")
    return {
        "biceps_long_peak_mm": float(r_el[:, i_bic].max()),
        "biceps_long_peak_at_deg": float(elbow_deg[int(np.argmax(r_el[:, i_bic]))]),
        "brd_peak_mm": float(r_el[:, i_brd].max()),
        "brd_peak_at_deg": float(elbow_deg[int(np.argmax(r_el[:, i_brd]))]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--session-s", type=float, default=300.0, help="free-guiding session length, s")
    ap.add_argument("--trials", type=int, default=2, help="assembly trials per backend")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results")
    ap.add_argument(
        "--workspace-only",
        action="store_true",
        help="only the +-40 N feasibility over the workspace (writes myoarm_workspace.md/json)",
    )
    ap.add_argument(
        "--observability-only",
        action="store_true",
        help="only the linear force-observability analysis (writes myoarm_observability.md/json)",
    )
    ap.add_argument(
        "--figure-only", action="store_true", help="only the moment-arm figure (myoarm_moment_arms.png)"
    )
    args = ap.parse_args()
    if args.figure_only:
        print(json.dumps(moment_arm_figure(args.out / "myoarm_moment_arms.png"), indent=2))
        return
    if args.observability_only:
        # free guiding only: the workstation protocol runs in phases (sweeps, holds, pushes), so a
        # chronological half split of it fits on some phases and tests on others (not a held-out
        # test of the electrodes); observability(protocol="workstation") stays for such analyses
        ob = {"runs": [observability(protocol="free_guiding")]}
        args.out.mkdir(parents=True, exist_ok=True)
        tmp = args.out / "myoarm_observability.json.tmp"
        tmp.write_text(json.dumps(ob, indent=2))
        os.replace(tmp, args.out / "myoarm_observability.json")
        md = _observability_markdown(ob)
        tmp = args.out / "myoarm_observability.md.tmp"
        tmp.write_text(md)
        os.replace(tmp, args.out / "myoarm_observability.md")
        print(md)
        return
    if args.workspace_only:
        ws = workspace_feasibility()
        args.out.mkdir(parents=True, exist_ok=True)
        tmp = args.out / "myoarm_workspace.json.tmp"
        tmp.write_text(json.dumps(ws, indent=2))
        os.replace(tmp, args.out / "myoarm_workspace.json")
        md = _workspace_markdown(ws)
        tmp = args.out / "myoarm_workspace.md.tmp"
        tmp.write_text(md)
        os.replace(tmp, args.out / "myoarm_workspace.md")
        print(md)
        return
    res: dict[str, Any] = {
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "loadavg_start": os.getloadavg(),
        },
        "command": f".venv/bin/python benchmarks/bench_myoarm.py --session-s {args.session_s:g} --trials {args.trials}",
    }
    res["cold_start"] = bench_cold_start()
    res["posture"] = bench_posture()
    res["sharing"] = bench_sharing()
    res["assembly"] = bench_assembly(args.trials)
    res["session"] = bench_session(args.session_s)
    res["machine"]["loadavg_end"] = os.getloadavg()
    args.out.mkdir(parents=True, exist_ok=True)
    tmp = args.out / "myoarm_bench.json.tmp"
    tmp.write_text(json.dumps(res, indent=2))
    os.replace(tmp, args.out / "myoarm_bench.json")
    md = _markdown(res)
    tmp = args.out / "myoarm_bench.md.tmp"
    tmp.write_text(md)
    os.replace(tmp, args.out / "myoarm_bench.md")
    print(md)


def _markdown(r: dict[str, Any]) -> str:
    cs, po, sh, se, asm = r["cold_start"], r["posture"], r["sharing"], r["session"], r["assembly"]
    la0, la1 = r["machine"]["loadavg_start"], r["machine"]["loadavg_end"]
    lines = [
        "# bench_myoarm: speed of the myoArm participant backend",
        "",
        f"Command: `{r['command']}` ({r['machine']['cpus']}-core machine shared with other jobs; "
        f"1-min load average {la0[0]:.1f} at start, {la1[0]:.1f} at end; wall times include that load, "
        "CPU times are this process's own).",
        "",
        "## Per-call costs",
        "",
        "| quantity | wall | CPU |",
        "| --- | ---: | ---: |",
        f"| first `MyoArm` (myo-sim compose + MuJoCo compile) | {cs['first_wall_s']:.2f} s | {cs['first_cpu_s']:.2f} s |",
        f"| further `MyoArm` (model cached) | {cs['next_wall_s'] * 1e3:.0f} ms | {cs['next_cpu_s'] * 1e3:.0f} ms |",
        f"| posture evaluation (`posture_terms`, cache miss) | {po['eval_wall_us']:.0f} us | {po['eval_cpu_us']:.0f} us |",
        f"| inverse kinematics, one guiding sub-step | {po['ik_wall_us']:.0f} us | {po['ik_cpu_us']:.0f} us |",
    ]
    for k in ("light", "myoarm"):
        s = sh[k]
        lines.append(
            f"| muscle sharing solve, {k} (M = {s['muscles']}) | {s['solve_wall_us']:.0f} us | {s['solve_cpu_us']:.0f} us |"
        )
    lines += [
        "",
        "## Sessions and the assembly loop",
        "",
        "| backend | session (1 kHz) wall | CPU | x real time | assembly env steps/s (wall / CPU) | participant stream steps/s (wall / CPU) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for k in ("light", "myoarm"):
        s, a = se[k], asm[k]
        lines.append(
            f"| {k} | {s['wall_s']:.1f} s for {s['session_s']:g} s | {s['cpu_s']:.1f} s | {s['realtime_factor']:.1f} | "
            f"{a['env_steps_per_s_wall']:.0f} / {a['env_steps_per_s_cpu']:.0f} | "
            f"{a['stream_steps_per_s_wall']:.0f} / {a['stream_steps_per_s_cpu']:.0f} |"
        )
    lines += [
        "",
        "Targets (issue): a 5-minute session at 1 kHz in <= 90 s on 2 cores; the assembly loop with this "
        "backend at >= 100 control steps/s.",
        "",
        "- One MuJoCo evaluation per 10 ms sharing sub-step (the participant core calls `posture_terms` once "
        "per sub-step; `share_rate_hz` = 100); the 1 kHz samples in between interpolate activations, not "
        "biomechanics.",
        "- Assembly rows: `CollabAssemblyEnv(force_source=..., participant_arm=backend)`, HumanFollower controller.",
        "- ForceSource in the assembly rows is a trivial RMS-linear map, not a trained estimator.",
        "",
    ]
    return "\n".join(lines)


def _observability_markdown(doc: dict[str, Any]) -> str:
    lines = [
        "# How much hand force do the electrodes see? (light vs myoArm, six vs eight electrodes)",
        "",
        "Command: `.venv/bin/python benchmarks/bench_myoarm.py --observability-only`",
        "",
    ]
    for ob in doc["runs"]:
        b = ob["backends"]
        lines += [
            f"## {ob['protocol']}",
            "",
            f"Participant seed {ob['seed']}, session 0, {ob['seconds']:g} s of the `{ob['protocol']}` protocol, one "
            "sample per 10 ms sub-step. Ordinary least squares (with intercept) fitted on the first half, R^2 of the "
            "produced hand force per axis (x, y, z) on the second half. Noise-free signals: this is about what the "
            "muscles under the electrodes carry, not about EMG noise.",
            "",
            "| features | " + " | ".join(f"{k} R^2 (x, y, z)" for k in b) + " |",
            "| --- |" + " --- |" * len(b),
        ]
        names: list[str] = []
        for v in b.values():
            names += [n for n in v["r2_test_half"] if n not in names]
        for name in names:
            cells = [str(v["r2_test_half"].get(name, "-")) for v in b.values()]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines += [
            "",
            "Muscles / electrodes: " + ", ".join(f"{k} {v['muscles']} / {v['electrodes']}" for k, v in b.items())
            + ". The `myoarm+bra+trilat` column is the same person as `myoarm` (same strengths and first six "
            "crosstalk scales) with two more electrodes; its session differs in the noise draws (the simulator "
            "draws per channel), so its six-electrode rows differ slightly from the `myoarm` column, and the "
            "six-vs-eight comparison is within that column. Adding the angles as linear terms can lower the "
            "held-out R^2 (the second half visits postures the first half did not, and a linear posture term "
            "extrapolates badly); it is shown for completeness.",
            "",
        ]
    lines += [
        "The workstation protocol is not tabulated: it runs in phases (sweeps, holds, pushes), so a chronological "
        "half split of it fits on some phases and tests on others, which says nothing about the electrodes. "
        "These are noise-free linear bounds. The test with EMG, the trained models and the closed loop (six vs eight "
        "electrodes on the same recordings; ADC on the estimated path) is in `force_estimated_path.md`, \"Six or "
        "eight electrodes on the myoArm\".",
        "",
    ]
    return "\n".join(lines)


def _workspace_markdown(ws: dict[str, Any]) -> str:
    lines = [
        "# myoArm: +-40 N over the shared workspace",
        "",
        "Command: `.venv/bin/python benchmarks/bench_myoarm.py --workspace-only`",
        "",
        "Unscaled myoArm (strength 1). Posture by `MyoArm.inverse_kinematics` at each point of a "
        f"{ws['grid']}x{ws['grid']}x{ws['grid']} grid over `WORKSPACE_CENTER_M +- WORKSPACE_HALF_EXTENT_M`; "
        "activations by bounded least squares (scipy `lsq_linear`, activation penalty 1e-6) for a hand force "
        "of +-40 N along each base axis; the worst case of the six is shown. Angles: elbow, abduction, "
        "flexion, internal rotation (deg).",
        "",
        "| offset from centre (m) | q (deg) | reach error (mm) | max activation | torque residual (N m) | largest passive force |",
        "| --- | --- | ---: | ---: | ---: | --- |",
    ]
    for r in ws["rows"]:
        lines.append(
            f"| {r['offset_m']} | {r['q_deg']} | {r['reach_error_mm']:.3f} | {r['max_activation_40n']:.2f} | "
            f"{r['max_torque_residual_nm']:.1e} | {r['max_passive_muscle']} {r['max_passive_n']:.0f} N |"
        )
    acts = [r["max_activation_40n"] for r in ws["rows"]]
    lines += ["", f"Max activation over all points and directions: {max(acts):.2f} (median {np.median(acts):.2f}).", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
