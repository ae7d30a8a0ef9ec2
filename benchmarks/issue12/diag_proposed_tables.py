"""Tables of the per-cycle logs of ``diag_proposed.py`` (issue 12): why the proposed controller fails on the estimate.

Usage: ``.venv/bin/python benchmarks/issue12/diag_proposed_tables.py LOG.npz PARTICIPANT POLICY_DIR [FAILED_TRIALS]``,
or ``... diag_proposed_tables.py bins LOG.npz [LOG.npz ...]`` (table 5 only, over several logs).

``FAILED_TRIALS``: comma list of the proposed controller's failed evaluation indices (default: read
from the log's summaries). Prints markdown tables:

1. the static response of both controllers (the proposed policy loaded from ``POLICY_DIR``, ADC
   fitted to the participant's demonstrations): lateral speed for a lateral force and its change;
2. per operator stage: the estimate's bias and mean absolute error against the intended force per
   axis, the commanded lateral speed, and the other controller's command on the same seen force
   (counterfactual: both controllers are stateless given (force, dforce) after the deadband);
3. the early descent (descend stage until the peg tip passes the hole's top, z < 0): lateral offset at
   its start and at z = 0, the drift, the share of cycles the deadband removes the lateral force, the
   seen lateral force, the commanded lateral speed and its outward part (away from the hole's axis),
   by controller and outcome (failed / succeeded);
3b. the same windows: the outward lateral speed each controller would command on the same seen
   force, with its dF and with dF = 0 (which part of the difference is the gain, which the dF term);
4. the contact stops: time from descent start and from z = 0 to the stop, lateral offset and the
   direction of the contact force against that offset;
5. (``bins``) trials by the lateral offset when the peg tip passes the hole's top: contact stops,
   mean peak contact force, and the commanded downward speed there.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from myocollab.control.actor_critic import ImitationACController
from myocollab.control.baselines import AdaptiveAdmittanceController
from myocollab.experiments.assembly_compare import prepare_participant


def f2(x: float) -> str:
    return "—" if not np.isfinite(x) else f"{x:.2f}"


def entry_bins(paths: list[str]) -> None:
    """Trials by the peg's lateral offset when its tip passes the hole's top (z = 0): contact stops and peak force."""
    edges = [0.0, 1.0, 1.5, 2.0, 2.5, 9.0]
    acc: dict[tuple[str, int], list[tuple[bool, float, float]]] = {}
    for path in paths:
        d = np.load(path)
        summ = {(s["controller"], s["trial"]): s for s in map(json.loads, d["summary"])}
        c, t, pos, v = d["controller"], d["trial"], d["pos"] * 1e3, d["v_cmd"] * 1e3
        for (name, i), s in summ.items():
            m = np.nonzero((c == name) & (t == i))[0]
            kz = np.nonzero(pos[m, 2] < 0)[0]
            if len(kz) == 0:
                continue
            off = float(np.hypot(*pos[m][kz[0], :2]))
            b = int(np.searchsorted(edges, off, side="right") - 1)
            vz = float(v[m][max(kz[0] - 4, 0):kz[0] + 1, 2].mean())
            acc.setdefault((name, b), []).append((s["safety_reason"] == "contact_force", s["peak_contact_force_n"], vz))
    print(f"\n**Lateral offset at the hole's top (z = 0) against the contact stops** ({' + '.join(paths)})\n")
    print("| offset at z = 0, mm | ADC: trials / contact stops / mean peak N / v_z mm/s | proposed: trials / contact stops / mean peak N / v_z mm/s |")
    print("|---|---|---|")
    for b in range(len(edges) - 1):
        cells = []
        for name in ("ADC", "proposed"):
            r = acc.get((name, b), [])
            cells.append(f"{len(r)} / {sum(x[0] for x in r)} / {np.mean([x[1] for x in r]):.1f} / {np.mean([x[2] for x in r]):+.1f}"
                         if r else "0")
        print(f"| {edges[b]:.1f}–{edges[b + 1]:.1f} | {cells[0]} | {cells[1]} |")


def main() -> None:
    if sys.argv[1] == "bins":
        entry_bins(sys.argv[2:])
        return
    d = np.load(sys.argv[1])
    pseed, policy_dir = int(sys.argv[2]), sys.argv[3]
    summ = [json.loads(s) for s in d["summary"]]
    if len(sys.argv) > 4:
        failed = {int(x) for x in sys.argv[4].split(",")}
    else:
        failed = {s["trial"] for s in summ if s["controller"] == "proposed" and not s["success"]}
    pol = ImitationACController.load(policy_dir)
    adc = AdaptiveAdmittanceController.from_demonstrations(prepare_participant(pseed).samples)
    ctl = {"proposed": pol, "ADC": adc}
    other = {"proposed": "ADC", "ADC": "proposed"}

    print(f"\n**Static response** (participant {pseed}; lateral speed v_x, mm/s, for F = (F_x, 0, F_z), dF = (dF_x, 0, 0); "
          f"the policy is per axis, so F_z does not change v_x)\n")
    print("| input | proposed | ADC |\n|---|---|---|")
    for fx, dfx in [(0, 0), (0.5, 0), (1, 0), (2, 0), (3, 0), (0, 0.5), (0, -0.5), (1, 0.5), (1, -0.5)]:
        f, df = np.array([fx, 0.0, -6.0]), np.array([dfx, 0.0, 0.0])
        print(f"| F_x {fx:+.1f} N, dF_x {dfx:+.1f} N/cycle | {1e3 * pol.act(f, df)[0]:+.2f} | {1e3 * adc.act(f, df)[0]:+.2f} |")

    c, t, st = d["controller"], d["trial"], d["stage"]
    fi, fe, fs, dfs, v, pos = (d[k] for k in ("f_intended", "f_est", "f_seen", "df_seen", "v_cmd", "pos"))
    cf = np.full_like(v, np.nan)  # the other controller's command on the same seen force
    for k in range(len(c)):
        cf[k] = ctl[other[str(c[k])]].act(fs[k].copy(), dfs[k].copy())
    print(f"\n**Per operator stage** (participant {pseed}, all logged trials; est − intended: mean / MAE, N; lateral "
          "speed |v_xy| mean, mm/s; 'other on same force': the other controller's command on the same seen force)\n")
    print("| controller | stage | cycles | bias x / y / z | MAE x / y / z | |v_xy| commanded | |v_xy| other on same force |")
    print("|---|---|---|---|---|---|---|")
    for name in ("ADC", "proposed"):
        for stage in ("transfer", "align", "descend"):
            m = (c == name) & (st == stage)
            if not m.any():
                continue
            e = fe[m] - fi[m]
            b, a = e.mean(0), np.abs(e).mean(0)
            vl, cl = np.hypot(v[m, 0], v[m, 1]).mean() * 1e3, np.hypot(cf[m, 0], cf[m, 1]).mean() * 1e3
            print(f"| {name} | {stage} | {m.sum()} | {b[0]:+.2f} / {b[1]:+.2f} / {b[2]:+.2f} | "
                  f"{a[0]:.2f} / {a[1]:.2f} / {a[2]:.2f} | {vl:.2f} | {cl:.2f} |")

    rows: dict[tuple[str, bool], list[list[float]]] = {}
    stops = []
    decomp: dict[tuple[str, bool, str], list[float]] = {}
    z3 = np.zeros(3)
    for name in ("ADC", "proposed"):
        for i in sorted(set(t[c == name].tolist())):
            m = np.nonzero((c == name) & (t == i))[0]
            s_ = st[m]
            kd = np.nonzero(s_ == "descend")[0]
            if len(kd) == 0:
                continue
            p = pos[m] * 1e3
            k0 = kd[0]
            below = np.nonzero(p[k0:, 2] < 0)[0]
            kz = k0 + below[0] if len(below) else len(m) - 1
            w = np.arange(k0, kz + 1)
            lat = np.hypot(p[:, 0], p[:, 1])
            out = p[w, :2] / np.maximum(lat[w, None], 1e-9)  # outward unit vector
            vo = (v[m][w, :2] * out).sum(1) * 1e3
            co = (cf[m][w, :2] * out).sum(1) * 1e3
            e = fe[m][w, :2] - fi[m][w, :2]
            eo = (e * out).sum(1)  # the estimate's lateral error along the outward direction
            zeroed = np.mean(np.hypot(fs[m][w, 0], fs[m][w, 1]) < 1e-9)
            fsl = np.hypot(fs[m][w, 0], fs[m][w, 1]).mean()
            io = (fi[m][w, :2] * out).sum(1)
            fail = i in failed
            for key, fn in (("proposed F, dF", lambda k: pol.act(fs[k].copy(), dfs[k].copy())),
                            ("proposed F, dF = 0", lambda k: pol.act(fs[k].copy(), z3.copy())),
                            ("ADC F, dF", lambda k: adc.act(fs[k].copy(), dfs[k].copy())),
                            ("ADC F, dF = 0", lambda k: adc.act(fs[k].copy(), z3.copy()))):
                vv = np.array([fn(k) for k in m[w]])
                decomp.setdefault((name, fail, key), []).append(float(((vv[:, :2] * out).sum(1) * 1e3).mean()))
            rows.setdefault((name, fail), []).append([
                lat[k0], lat[kz], lat[kz] - lat[k0], (kz - k0) * 0.05, zeroed, eo.mean(), io.mean(),
                fe[m][w, 2].mean(), fi[m][w, 2].mean(), fsl, np.hypot(v[m][w, 0], v[m][w, 1]).mean() * 1e3,
                vo.mean(), co.mean(), v[m][max(kz - 4, k0):kz + 1, 2].mean() * 1e3])
            summ_i = next(s for s in summ if s["controller"] == name and s["trial"] == i)
            if summ_i["safety_reason"] == "contact_force":
                cv = d["contact_vec"][m][-1]
                cos = float(cv[:2] @ p[-1, :2] / max(np.hypot(*cv[:2]) * lat[-1], 1e-9))
                stops.append((name, i, (len(m) - 1 - k0) * 0.05, (len(m) - 1 - kz) * 0.05, lat[kz], lat[-1], p[-1, 2],
                              cv, cos, summ_i["peak_contact_force_n"]))
    print(f"\n**Early descent** (participant {pseed}; from the first descend cycle until the peg tip passes z = 0; "
          "means over trials; outward = along the peg's lateral offset, away from the hole's axis)\n")
    print("| controller | trials | lateral offset at start, mm | at z = 0, mm | drift, mm | duration, s | "
          "deadband removes F_xy (share of cycles) | estimate error outward, N | intended outward, N | "
          "F_z est / intended, N | seen |F_xy|, N | |v_xy| cmd, mm/s | v outward cmd, mm/s | v outward other on same force, mm/s | "
          "v_z cmd, last 5 cycles before z = 0, mm/s |")
    print("|" + "---|" * 15)
    for (name, fail), r in sorted(rows.items(), key=lambda kv: (kv[0][0] != "ADC", kv[0][1])):
        a = np.asarray(r)
        mu = a.mean(0)
        lab = f"{'failed (proposed)' if fail else 'others'} ({len(a)})"
        print(f"| {name} | {lab} | {f2(mu[0])} | {f2(mu[1])} (max {f2(a[:, 1].max())}) | {mu[2]:+.2f} | {f2(mu[3])} | "
              f"{f2(mu[4])} | {mu[5]:+.2f} | {mu[6]:+.2f} | {mu[7]:+.2f} / {mu[8]:+.2f} | {f2(mu[9])} | {f2(mu[10])} | "
              f"{mu[11]:+.2f} | {mu[12]:+.2f} | {mu[13]:+.2f} |")
    print(f"\n**Early descent, outward lateral speed (mm/s) each controller would command on the same seen force** "
          f"(participant {pseed}; with its dF and with dF set to 0; rows: whose trials)\n")
    keys = ("proposed F, dF", "proposed F, dF = 0", "ADC F, dF", "ADC F, dF = 0")
    print("| trials of | outcome | " + " | ".join(keys) + " |\n|---|---|" + "---|" * len(keys))
    for name in ("ADC", "proposed"):
        for fail in (False, True):
            if (name, fail, keys[0]) in decomp:
                print(f"| {name} | {'failed (proposed)' if fail else 'others'} | "
                      + " | ".join(f"{np.mean(decomp[(name, fail, k)]):+.2f}" for k in keys) + " |")
    if stops:
        print(f"\n**Contact stops** (participant {pseed})\n")
        print("| controller | trial | s from descent start | s from z = 0 | offset at z = 0, mm | offset at stop, mm | "
              "z at stop, mm | contact force at stop x / y / z, N | cos(contact_xy, offset) | peak, N |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name, i, t0, tz, lz, ls, zs, cv, cos, pk in stops:
            print(f"| {name} | {i} | {t0:.2f} | {tz:.2f} | {lz:.2f} | {ls:.2f} | {zs:.2f} | "
                  f"{cv[0]:+.1f} / {cv[1]:+.1f} / {cv[2]:+.1f} | {cos:+.2f} | {pk:.1f} |")


if __name__ == "__main__":
    main()
