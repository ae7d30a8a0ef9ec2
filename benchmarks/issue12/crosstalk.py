"""Is the estimate's lateral error a crosstalk from the z force? (issue 12, a look on per-cycle logs).

Usage: ``.venv/bin/python benchmarks/issue12/crosstalk.py DIAG.npz [DIAG.npz ...]`` (logs written by
``diag_estimated.py``). Per log and stage group (``near hole`` = align + descend, and all cycles):
the least-squares fit ``err_a = c_a + k_ax F_x + k_ay F_y + k_az F_z`` of the estimate's error
(estimate - intended force) on each lateral axis a in {x, y} against the intended force, the
share of the error variance the z term explains (partial R^2), and the error's cycle-to-cycle s.d.
(s.d. of its first difference / sqrt 2, i.e. the white part) beside its total s.d.
"""

from __future__ import annotations

import sys

import numpy as np


def fit(err: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Coefficients (c, kx, ky, kz), R^2 of the full fit, R^2 gained by the z term."""
    x = np.column_stack([np.ones(len(f)), f])
    coef, *_ = np.linalg.lstsq(x, err, rcond=None)
    r2 = 1 - np.var(err - x @ coef) / max(np.var(err), 1e-12)
    xz = x[:, :3]
    c2, *_ = np.linalg.lstsq(xz, err, rcond=None)
    r2_noz = 1 - np.var(err - xz @ c2) / max(np.var(err), 1e-12)
    return coef, float(r2), float(r2 - r2_noz)


def main() -> None:
    for path in sys.argv[1:]:
        d = np.load(path, allow_pickle=True)
        err = d["f_est"] - d["f_intended"]
        near = np.isin(d["stage"], ["align", "descend"])
        for label, m in (("near hole", near), ("all", np.ones(len(err), bool))):
            if m.sum() < 10:
                continue
            for a, name in ((0, "x"), (1, "y")):
                coef, r2, dz = fit(err[m, a], d["f_intended"][m])
                e = err[m, a]
                same = np.diff(d["trial"][m]) == 0
                white = np.std(np.diff(e)[same]) / np.sqrt(2)
                print(f"{path} {label:9s} err_{name}: bias {e.mean():+.2f} N, s.d. {e.std():.2f} (cycle-to-cycle {white:.2f}) N; "
                      f"k_{name}z {coef[3]:+.3f} N/N, k_{name}x {coef[1]:+.3f}, k_{name}y {coef[2]:+.3f}; "
                      f"R2 {r2:.2f}, of it z {dz:.2f}; n {int(m.sum())}")


if __name__ == "__main__":
    main()
