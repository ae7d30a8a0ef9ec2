"""Per-call cost of the compiled hot-path kernels against their reference, in the same run.

* GPRIL ``act`` (kernel-weight product) vs the same controller through scikit-learn's
  ``GaussianProcessRegressor.predict`` (``predict_sklearn``), 3 axes;
* fuzzy sub-motion classification of a 3-vector: compiled ``classify_into`` / ``classify`` vs
  the numpy definition ``argmax(sub_motion_scores)``;
* ADC ``act`` vs the numpy form of Eq. 28 (gains, speed) + ``sanitize_velocity``;
* the batch-1 AGA-TGNN streaming step against torch eager ``ForceNet.step``, and
  ``StreamingForceEstimator.update`` (one compiled call per chunk: features, decimation,
  normalisers, history, step) for one model step (10 raw samples), one 50 ms cycle (50 samples,
  5 model steps) and one 1 ms cycle (1 sample), beside the stage-by-stage path (the previous
  one, still taken by FOS and ONNX models) on the same chunks.

Times are best-of-repeats and medians of per-call means (CPU time of this process beside wall
time); the machine load is recorded. Writes ``docs/results/bench_kernels.{json,md}``.

Run: ``nice -n 5 .venv/bin/python benchmarks/bench_kernels.py [--quick]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _common import per_call_us, plain_numpy_step  # noqa: E402  (benchmarks/ is on sys.path when a script runs)

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "results"


def per_call_summary(fn: Callable[[], object], calls: int, repeats: int) -> dict[str, float]:
    """Best and median wall, best CPU microseconds per call over ``repeats`` runs of ``calls`` calls."""
    wall, cpu = per_call_us(fn, calls, repeats)
    return {"best_wall_us": min(wall), "median_wall_us": statistics.median(wall), "best_cpu_us": min(cpu)}


def _pct(fn: Callable[[], object], n: int) -> dict[str, float]:
    for _ in range(200):
        fn()
    ts = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        ts[i] = time.perf_counter() - t0
    ts *= 1e6
    return {"p50_us": float(np.percentile(ts, 50)), "p99_us": float(np.percentile(ts, 99)), "n": n}


def bench_force_step(n: int) -> dict[str, object]:
    """AGA-TGNN step: compiled (the package's), plain numpy (the previous NumpyStep), torch eager, ONNX Runtime."""
    import tempfile

    import torch

    from myocollab.force.export import OnnxForceModel, export_onnx
    from myocollab.force.registry import make_estimator
    from myocollab.force.streaming import StreamingForceEstimator
    from myocollab.sim.participant import Participant

    torch.set_num_threads(1)
    rec = Participant(0).simulate_session(30.0, 0)
    est = make_estimator("aga-tgnn", epochs=1).fit(rec)
    st = est.stepper
    st.warm_up()
    d, c, a = est.history_len, est.spec_.n_channels, est.spec_.n_angles
    rng = np.random.default_rng(0)
    e_hist, a_hist = rng.standard_normal((d, c)), rng.standard_normal((d, a))
    lag, ang = np.ascontiguousarray(e_hist.T), a_hist[-1].copy()

    def numpy_step(state: list) -> tuple:  # type: ignore[type-arg]
        """The previous NumpyStep.step: numpy encoder and LSTM (the plain-numpy reference)."""
        return plain_numpy_step(st, lag, ang, state)

    net32, net64 = est.net_.eval(), est.net64
    lt, at = torch.from_numpy(lag).float(), torch.from_numpy(ang).float()
    s32 = net32.init_state()

    def torch_step() -> object:
        with torch.inference_mode():
            return net32.step(lt, at, s32)

    # agreement over a random sequence of steps, state carried
    s_np, s_t64, s_t32 = st.init_state(), net64.init_state(), net32.init_state()
    d64 = d32 = 0.0
    check = 200
    for _ in range(check):
        lg, an = rng.standard_normal((c, lag.shape[1])), rng.standard_normal(a)
        y, s_np = st.step(lg, an, s_np)
        with torch.inference_mode():
            y64, s_t64 = net64.step(torch.from_numpy(lg), torch.from_numpy(an), s_t64)
            y32, s_t32 = net32.step(torch.from_numpy(lg).float(), torch.from_numpy(an).float(), s_t32)
        d64 = max(d64, float(np.abs(y - y64.numpy()).max()))
        d32 = max(d32, float(np.abs(y - y32.numpy()).max()))
    s0 = st.init_state()
    carried = [st.init_state()]

    def step_carried() -> None:  # the usual loop: each step gets the state the previous one returned
        carried[0] = st.step(lag, ang, carried[0])[1]

    rows: dict[str, dict[str, float]] = {
        "compiled NumpyStep.step (numba encoder + LSTM cell)": _pct(lambda: st.step(lag, ang, s0), n),
        "compiled NumpyStep.step, state carried (each step gets the previous step's state)": _pct(step_carried, n),
        "plain numpy step (previous NumpyStep)": _pct(lambda: numpy_step(s0), n),
        "torch eager ForceNet.step (float32)": _pct(torch_step, max(n // 3, 200)),
    }
    with tempfile.TemporaryDirectory() as tmp:
        sub = Path(tmp) / "model"
        export_onnx(est, sub)
        om = OnnxForceModel.load(sub)
        so = om.init_state()
        rows["ONNX Runtime step"] = _pct(lambda: om.step_normalised(e_hist, a_hist, so), n)
    load0 = os.getloadavg()
    sfe = StreamingForceEstimator(est)
    sfe.warm_up()
    ref = StreamingForceEstimator(est, fused=False)  # the stage-by-stage path (FOS / ONNX models take it)
    ref.warm_up()
    q = sfe.spec.decimation
    # both paths give the same estimates (bit for bit) on the benchmark's chunks
    same = np.array_equal(sfe.update_all(rec.emg, rec.angles), ref.update_all(rec.emg, rec.angles))
    sfe.reset()
    ref.reset()

    def updater(s: StreamingForceEstimator, m: int) -> Callable[[], object]:
        k = [0]
        n_chunks = rec.n_samples // m - 1

        def update() -> object:
            i = k[0] % n_chunks
            k[0] += 1
            return s.update(rec.emg[i * m : (i + 1) * m], rec.angles[i * m : (i + 1) * m])

        return update

    # (the first key is the one benchmarks/speed_rows.py reads)
    chunk_rows = {
        "one model step": (q, 1.0),
        "one 50 ms cycle": (5 * q, 5.0),
        "one 1 ms cycle": (1, 1 / q),
    }
    steps_per_call: dict[str, float] = {}
    samples_per_call: dict[str, int] = {}
    for what, (m, steps) in chunk_rows.items():
        for label, s, calls in (("StreamingForceEstimator.update", sfe, n), ("stage-by-stage update, previous path", ref, max(n // 3, 200))):
            name = f"{label} ({what})"
            rows[name] = _pct(updater(s, m), calls)
            steps_per_call[name], samples_per_call[name] = steps, m
    # where the stage-by-stage path's time goes, one model step (10 samples) split into its calls
    e10, a10 = np.ascontiguousarray(rec.emg[:q]), np.ascontiguousarray(rec.angles[:q])
    f10 = ref._features.process(e10)
    st_ref = ref.model.init_state()
    m_stages: dict[str, Callable[[], object]] = {
        "input check (_check)": lambda: ref._check(e10, a10),
        "features (StreamingFeatures.process)": lambda: ref._features.process(e10),
        "2 decimators (StreamingDecimator.process)": lambda: (ref._dec_e.process(f10), ref._dec_a.process(a10)),
        "normalise + history (_push_history)": lambda: ref._push(ref._lag, ref._ahist, f10[-1], a10[-1], ref._mu_e,
                                                                  ref._sd_e, ref._mu_a, ref._sd_a, False),
        "network step (step_normalised)": lambda: ref.model.step_normalised(ref._lag.T, ref._ahist, st_ref),
    }
    stages = {name: _pct(fn, max(n // 3, 200)) for name, fn in m_stages.items()}
    ref.reset()
    fused = _fused_split(sfe, st, e10, a10, lag, ang, n)
    load1 = os.getloadavg()
    return {
        "stage_split_previous_path": stages,
        "fused_split": fused,
        "model": f"aga-tgnn, hidden {st.hidden}, LSTM input {st.layers[0][0].shape[1] - st.hidden}, "
        f"{len(st.layers)} layer(s), lag {lag.shape[1]}",
        "decimation": q,
        "rows": rows,
        "check_steps": check,
        "max_abs_diff_vs_torch64": d64,
        "max_abs_diff_vs_torch32": d32,
        "model_steps_per_call": steps_per_call,
        "raw_samples_per_call": samples_per_call,
        "compiled_equals_stage_by_stage": same,
        "loadavg_update_rows": [list(load0), list(load1)],
    }


def _fused_split(sfe: object, st: object, e10: np.ndarray, a10: np.ndarray, lag: np.ndarray, ang: np.ndarray,
                 n: int) -> dict[str, dict[str, float]]:
    """Where the fused path's one-model-step update goes: the network step kernel run back to back
    from compiled code (its arithmetic, no call overhead), the same kernel called from Python (25
    arguments unboxed per call) and as ``NumpyStep.step`` calls it (``_net_step_packed``, 10
    arguments, the weight matrices stored as float32), the features kernel, the whole ``_chunk_update`` call for a 10-sample chunk (8
    arguments), and ``update`` itself, all in this run (p50/p99 per call, us)."""
    import numba

    from myocollab.force.nets import _net_step, _net_step_packed
    from myocollab.signals.features import _fused_chain

    kern = _net_step.compiled()
    flags, arrays = st.kernel_params()  # type: ignore[attr-defined]
    n_layers, hsz = len(st.layers), st.hidden  # type: ignore[attr-defined]
    args = (lag, ang, *flags, *arrays, np.zeros((n_layers, hsz)), np.zeros((n_layers, hsz)),
            np.zeros(st.n_scratch), np.empty(st.w_f.shape[0]))  # type: ignore[attr-defined]

    @numba.njit(nogil=True)
    def steps(reps: int, *a: object) -> None:
        for _ in range(reps):
            kern(*a)

    reps = 50
    steps(1, *args)
    loop = _pct(lambda: steps(reps, *args), max(n // 10, 100))
    fe = sfe._features  # type: ignore[attr-defined]
    chain = _fused_chain.compiled()
    sos, period, b0, keep = fe.kernel_constants

    f_in, f_out = sfe._fst[0].copy(), sfe._fst[0].copy()  # type: ignore[attr-defined]  # a features state (copies)

    def features() -> object:
        return chain(e10, sos, f_in, f_out, 0, period, b0, keep, sfe._fbuf)  # type: ignore[attr-defined]

    def chunk() -> object:  # the compiled call of update() for this chunk (it advances the stream, as update does)
        s = sfe
        return s._chunk(e10, a10, s._out0, s._fbuf, s._buf, s._mats, s._layout, s._ints)  # type: ignore[attr-defined]

    packed = _net_step_packed.compiled()
    hc, hc_new = np.zeros((2, n_layers, hsz)), np.zeros((2, n_layers, hsz))
    p_args = (lag, ang, *st.packed_params(), hc, hc_new, np.zeros(st.n_scratch), np.empty(st.w_f.shape[0]))  # type: ignore[attr-defined]

    sfe.reset()  # type: ignore[attr-defined]
    sfe.update(e10, a10)  # type: ignore[attr-defined]  # past the first step's edge padding
    out = {
        f"network step kernel, back to back in compiled code (per step, {reps} per timed call)":
            {k: (v / reps if k != "n" else v) for k, v in loop.items()},
        "network step kernel called from Python (_net_step, 25 arguments)": _pct(lambda: kern(*args), n),
        "network step kernel as NumpyStep.step calls it (_net_step_packed, 10 arguments, float32 matrices)": _pct(lambda: packed(*p_args), n),
        "features kernel called from Python (_fused_chain, 10 x 6 samples)": _pct(features, n),
        "chunk kernel called from Python (_chunk_update, 8 arguments, 10 samples, one model step)": _pct(chunk, n),
        "StreamingForceEstimator.update (10 samples, one model step)": _pct(lambda: sfe.update(e10, a10), n),  # type: ignore[attr-defined]
    }
    sfe.reset()  # type: ignore[attr-defined]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    reps = 3 if args.quick else 7
    calls = 300 if args.quick else 3000

    from myocollab.control.baselines import AdaptiveAdmittanceController, GPRILController
    from myocollab.control.fuzzy import FuzzySubMotionClassifier, SubMotion, sub_motion_scores
    from myocollab.experiments.assembly_compare import BUDGETS, prepare_participant
    from myocollab.safety import sanitize_velocity

    load0 = os.getloadavg()
    setup = prepare_participant(1)
    clf = FuzzySubMotionClassifier.from_forces(*setup.samples.pooled()[:2])
    gp = GPRILController(max_samples_per_model=BUDGETS["quick"].gpril_samples_per_model, random_state=0).fit(setup.samples, clf)
    gp.warm_up()
    clf.warm_up()
    adc = AdaptiveAdmittanceController.from_demonstrations(setup.samples)
    adc.warm_up()
    rng = np.random.default_rng(0)
    f = rng.normal(size=3) * clf.force_max_n
    df = rng.normal(size=3) * clf.dforce_max_n
    part = np.empty(3, dtype=np.int64)

    def gp_sklearn() -> np.ndarray:
        return sanitize_velocity(gp.predict_sklearn(f, df), gp.v_max_m_s).velocity_m_s

    def fuzzy_numpy() -> np.ndarray:
        z = sub_motion_scores(f, df, clf.force_max_n, clf.dforce_max_n)
        out = np.argmax(z, axis=1)
        out[z.sum(axis=1) <= 0.0] = SubMotion.FA
        return out

    def adc_numpy() -> np.ndarray:
        kp, kd = adc.gains(f)
        return sanitize_velocity((kp * f + kd * df / adc.cycle_s) / 1000.0, adc.v_max_m_s).velocity_m_s

    assert np.allclose(gp.act(f, df), gp_sklearn(), rtol=0, atol=1e-9)
    assert np.array_equal(clf.classify(f, df), fuzzy_numpy())
    assert np.array_equal(adc.act(f, df), adc_numpy())
    pairs: dict[str, tuple[Callable[[], object], Callable[[], object]]] = {
        "GPRIL act (3 axes)": (lambda: gp.act(f, df), gp_sklearn),
        "fuzzy classify_into (3 axes)": (lambda: clf.classify_into(f, df, part), fuzzy_numpy),
        "fuzzy classify (3 axes, validated)": (lambda: clf.classify(f, df), fuzzy_numpy),
        "ADC act (3 axes)": (lambda: adc.act(f, df), adc_numpy),
    }
    rows = {}
    for name, (new, ref) in pairs.items():
        a = per_call_summary(new, calls if "GPRIL" not in name else max(calls // 10, 100), reps)
        b = per_call_summary(ref, calls if "GPRIL" not in name else max(calls // 10, 100), reps)
        rows[name] = {"kernel": a, "reference": b, "speedup_best_cpu": b["best_cpu_us"] / a["best_cpu_us"]}
        print(f"{name}: {a['best_cpu_us']:.2f} us vs reference {b['best_cpu_us']:.2f} us ({rows[name]['speedup_best_cpu']:.1f}x)")
    sv = per_call_summary(lambda: sanitize_velocity(f, 0.02), calls, reps)
    force = bench_force_step(400 if args.quick else 3000)
    load1 = os.getloadavg()
    cmd = "nice -n 5 .venv/bin/python benchmarks/bench_kernels.py" + (" --quick" if args.quick else "")
    res = {
        "command": cmd,
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "loadavg_before": list(load0),
        "loadavg_after": list(load1),
        "python": sys.version.split()[0],
        "gpril_samples_per_model": BUDGETS["quick"].gpril_samples_per_model,
        "rows": rows,
        "sanitize_velocity_us": sv,
        "aga_tgnn_step": force,
    }
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_kernels.json").write_text(json.dumps(res, indent=2) + "\n")
    md = [
        "# Hot-path kernels against their references (same run)",
        "",
        f"Command: `{cmd}` ({res['date_utc']}; 2 cores shared with other agents, load average before "
        f"{load0[0]:.2f}, after {load1[0]:.2f}). Microseconds per call, best of {reps} (CPU time of this process; "
        "median wall beside it).",
        "",
        "| what | kernel us (CPU best) | kernel us (wall median) | reference us (CPU best) | reference us (wall median) | ratio |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, r in rows.items():
        k, b = r["kernel"], r["reference"]
        md.append(
            f"| {name} | {k['best_cpu_us']:.2f} | {k['median_wall_us']:.2f} | {b['best_cpu_us']:.2f} | "
            f"{b['median_wall_us']:.2f} | {r['speedup_best_cpu']:.1f}x |"
        )
    md += [
        "",
        "References: GPRIL through scikit-learn's `GaussianProcessRegressor.predict` (the quick budget's "
        f"{res['gpril_samples_per_model']} samples per sub-motion model); fuzzy `argmax(sub_motion_scores)` in numpy; "
        "ADC `gains` + Eq. 28 in numpy. All three give the same output as the kernel (asserted before timing; "
        "GPRIL to 1e-9, the others exactly).",
        "",
        f"`myocollab.safety.sanitize_velocity` on a 3-vector (called by every controller and by the safety layer): "
        f"{sv['best_cpu_us']:.2f} us CPU best, {sv['median_wall_us']:.2f} us wall median.",
        "",
        f"## AGA-TGNN batch-1 streaming step ({force['model']})",
        "",
        "Per-call latency percentiles over consecutive calls (wall time, us). `model step` = one "
        "`step_normalised` (encoder + LSTM + head); `update` = `StreamingForceEstimator.update` with raw EMG "
        "chunks (features, decimation, normalisers, history, step, de-normalisation): for the neural models one "
        "compiled call per chunk (`_chunk_update`); the `stage-by-stage` rows run the same stages from Python "
        f"(the previous path, still the one of FOS and ONNX models) on the same chunks. {force['decimation']} "
        "raw samples make one model step. Target: update p99 <= 30 us per model step.",
        "",
        f"Load average (1 / 5 / 15 min) around the update rows: "
        f"{' / '.join(f'{v:.2f}' for v in force['loadavg_update_rows'][0])} before, "
        f"{' / '.join(f'{v:.2f}' for v in force['loadavg_update_rows'][1])} after. "
        f"Compiled and stage-by-stage estimates over the whole benchmark recording bit-identical: "
        f"{force['compiled_equals_stage_by_stage']}.",
        "",
        "| implementation | p50 us | p99 us | ratio to torch eager (p50) |",
        "| --- | ---: | ---: | ---: |",
    ]
    t50 = force["rows"]["torch eager ForceNet.step (float32)"]["p50_us"]
    for name, r in force["rows"].items():
        steps = force["model_steps_per_call"].get(name, 1)
        m = force["raw_samples_per_call"].get(name)
        label = name if m is None else f"{name}: {m} sample{'s' if m > 1 else ''}, {steps:g} model step(s) per call"
        md.append(f"| {label} | {r['p50_us']:.1f} | {r['p99_us']:.1f} | {steps * t50 / r['p50_us']:.1f}x |")
    split = force["stage_split_previous_path"]
    md += [
        "",
        "Where the stage-by-stage path's time goes (each call of one 10-sample model step timed alone, same "
        "run; the rest of its update is Python glue: loop, output array, de-normalisation in numpy):",
        "",
        "| stage | p50 us | p99 us |",
        "| --- | ---: | ---: |",
        *(f"| {k} | {v['p50_us']:.1f} | {v['p99_us']:.1f} |" for k, v in split.items()),
        f"| sum of the stages | {sum(v['p50_us'] for v in split.values()):.1f} | |",
        "",
        "Where the fused path's one-model-step update goes (same run; the same 10-sample chunk each call; the "
        "difference between the chunk kernel and `update` is `update`'s Python: the input type checks and the "
        "returned copy; shapes, finiteness, the feature and decimator state are handled inside the kernel):",
        "",
        "| piece | p50 us | p99 us |",
        "| --- | ---: | ---: |",
        *(f"| {k} | {v['p50_us']:.2f} | {v['p99_us']:.2f} |" for k, v in force["fused_split"].items()),
    ]
    md += [
        "",
        "Ratio: the torch eager step's p50 times the model steps the call makes (5 for the 50 ms cycle, "
        "1/10 on average for a 1-sample call), over the row's p50; the torch reference is the network step "
        "alone (no features, normalisers or history).",
        "",
        f"Largest difference of the compiled step from torch (float64 net) over {force['check_steps']} random "
        f"steps: {force['max_abs_diff_vs_torch64']:.1e}; from the float32 torch module: "
        f"{force['max_abs_diff_vs_torch32']:.1e} (normalised force units).",
        "",
    ]
    (OUT / "bench_kernels.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
