"""Muscle sharing (static optimisation) and the produced force of Eq. 3."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from myocollab.sim.participant.base import WORKSPACE_CENTER_M
from myocollab.sim.participant.light_arm import LIGHT_MUSCLE_NAMES, ArmParams, LightArm
from myocollab.sim.participant.sharing import (
    MuscleSharing,
    force_map,
    produced_force,
    solve_sharing_dual,
)

M = len(LIGHT_MUSCLE_NAMES)
IDX = {n: i for i, n in enumerate(LIGHT_MUSCLE_NAMES)}


def _terms(seed: int = 3, offset: tuple[float, float, float] = (0.0, 0.0, 0.0)):
    arm = LightArm(ArmParams.sample(np.random.default_rng(seed)))
    q = arm.inverse_kinematics(np.asarray(WORKSPACE_CENTER_M) + offset)
    return arm.posture_terms(q)


def test_eq3_hand_computed_case() -> None:
    # J^T F = R f - tau_g solved for F: build the torques from a known force.
    jac = np.array([[0.1, 0.3, 0.0, 0.2], [0.0, -0.2, 0.4, 0.1], [0.3, 0.0, 0.1, -0.1]])
    f_known = np.array([3.0, -4.0, 12.0])
    tau_g = np.array([0.5, -0.2, 1.0, 0.3])
    r = np.eye(4)  # four "muscles", one per joint, unit moment arms
    f_msc = jac.T @ f_known + tau_g
    np.testing.assert_allclose(produced_force(jac, r, f_msc, tau_g), f_known, atol=1e-12)
    # Batched form and the explicit pseudo-inverse.
    batch = produced_force(jac, r, np.stack([f_msc, 2 * f_msc - tau_g]), tau_g)
    np.testing.assert_allclose(batch, np.stack([f_known, 2 * f_known]), atol=1e-12)
    np.testing.assert_allclose(force_map(jac), np.linalg.pinv(jac.T), atol=1e-12)
    # A torque in the null space of J (the swivel direction) produces no hand force.
    null = np.linalg.svd(jac)[2][-1]
    np.testing.assert_allclose(produced_force(jac, r, tau_g + null, tau_g), 0.0, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_dual_solver_matches_bounded_least_squares(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a_mat = rng.normal(0, 1, (4, M))
    b = rng.normal(0, 2.0, 4)
    lb = rng.uniform(0.0, 0.1, M)
    ub = np.ones(M)
    rho = 1e3
    x, mu, _ = solve_sharing_dual(a_mat, b, lb, ub, rho)
    # Same problem as a bounded linear least squares: || [I; sqrt(rho) A] x - [0; sqrt(rho) b] ||^2.
    ref = lsq_linear(
        np.vstack([np.eye(M), np.sqrt(rho) * a_mat]),
        np.concatenate([np.zeros(M), np.sqrt(rho) * b]),
        bounds=(lb, ub),
        tol=1e-12,
        method="bvls",
    ).x
    np.testing.assert_allclose(x, ref, atol=1e-6)
    assert np.all(x >= lb - 1e-12) and np.all(x <= ub + 1e-12)
    # Warm start from the solution converges at once to the same point.
    x2, _, it = solve_sharing_dual(a_mat, b, lb, ub, rho, mu)
    np.testing.assert_allclose(x2, x, atol=1e-12)
    assert it <= 1


@pytest.mark.parametrize(
    "force",
    [(0, 0, 0), (20, 0, 0), (-20, 0, 0), (0, 15, 0), (0, -25, 0), (0, 0, 30), (0, 0, -30), (10, -10, 10)],
)
def test_feasible_demands_are_produced_by_the_solved_activations(force: tuple[float, float, float]) -> None:
    jac, r, fa, fp, tg = _terms()
    sharing = MuscleSharing(M, np.full(M, 0.02))
    demand = np.asarray(force, dtype=float)
    a, effort = sharing.solve(jac, r, fa, fp, tg, demand, cocontraction=0.1)
    assert effort < 1.0
    assert np.all(a >= 0.02 - 1e-12) and np.all(a <= 1.0 + 1e-12)
    f = produced_force(jac, r, a * fa + fp, tg)
    np.testing.assert_allclose(f, demand, atol=0.05 + 0.002 * np.linalg.norm(demand))
    # Full torque balance, swivel component included (within 0.3 % of joint capacity).
    tau = r @ (a * fa + fp)
    cap = np.abs(r * fa).sum(axis=1)
    assert np.all(np.abs(tau - jac.T @ demand - tg) < 3e-3 * cap)


def test_infeasible_demand_gives_least_squares_compromise() -> None:
    jac, r, fa, fp, tg = _terms()
    sharing = MuscleSharing(M, np.full(M, 0.02))
    demand = np.array([0.0, 0.0, 400.0])
    a, effort = sharing.solve(jac, r, fa, fp, tg, demand, cocontraction=0.1)
    assert effort > 1.0
    assert np.isclose(a, 1.0).sum() >= 2  # saturated muscles
    f = produced_force(jac, r, a * fa + fp, tg)
    assert 0 < f[2] < 400.0 and np.all(np.isfinite(f))


def test_biceps_and_triceps_take_turns_and_cocontraction_raises_antagonists() -> None:
    jac, r, fa, fp, tg = _terms()
    # Pushing down on the handle needs elbow extension, pulling up needs flexion.
    down = MuscleSharing(M, np.full(M, 0.02)).solve(jac, r, fa, fp, tg, np.array([0, 0, -30.0]), 0.0)[0]
    up = MuscleSharing(M, np.full(M, 0.02)).solve(jac, r, fa, fp, tg, np.array([0, 0, 30.0]), 0.0)[0]
    assert down[IDX["triceps"]] > up[IDX["triceps"]] and up[IDX["biceps"]] > down[IDX["biceps"]]
    # With co-contraction the antagonist of the push rises, and the flexors work against it.
    up_cc = MuscleSharing(M, np.full(M, 0.02)).solve(jac, r, fa, fp, tg, np.array([0, 0, 30.0]), 0.3)[0]
    assert up_cc[IDX["triceps"]] > up[IDX["triceps"]] + 0.02

    def flexor_torque(a: np.ndarray) -> float:
        t = r[0] * a * fa
        return float(t[t > 0].sum())

    assert flexor_torque(up_cc) > flexor_torque(up) + 0.5  # N m


def test_sharing_rejects_bad_floor() -> None:
    with pytest.raises(ValueError, match="a_min"):
        MuscleSharing(M, np.full(M, 1.5))
    with pytest.raises(ValueError, match="a_min"):
        MuscleSharing(M, np.zeros(3))


def test_psi_kernel_equals_the_numpy_expression_bit_for_bit() -> None:
    from myocollab.sim.participant.sharing import _psi

    rng = np.random.default_rng(5)
    for _ in range(300):
        n = int(rng.integers(1, 40))
        s = rng.normal(0, 2, n) * 10.0 ** rng.uniform(-6, 6, n)
        lb = rng.uniform(-1, 0.5, n)
        ub = lb + rng.uniform(0, 1, n)
        s[rng.random(n) < 0.05] = np.nan
        s[rng.random(n) < 0.05] = lb[0]  # on a bound
        ref = np.where(s < lb, s * lb - 0.5 * lb * lb, np.where(s > ub, s * ub - 0.5 * ub * ub, 0.5 * s * s))
        out = np.empty(n)
        _psi(s, lb, ub, out)
        np.testing.assert_array_equal(out, ref)  # equal bits (NaN where NaN)


def test_kernel_sum_is_numpys_pairwise_sum_bit_for_bit() -> None:
    # the kernels' sums (row capacities, the dual objective) must round as numpy's sum does
    from myocollab.sim.participant.sharing import _np_sum

    rng = np.random.default_rng(7)
    for n in [*range(1, 40), 127, 128, 129, 200, 256, 257, 300, 512]:
        x = rng.normal(0, 1, n) * 10.0 ** rng.uniform(-8, 8, n)  # wide range: order matters
        assert _np_sum(x) == np.sum(x)
        assert _np_sum(np.abs(x)) == np.abs(x[None, :]).sum(axis=1)[0]


def test_kernel_spd_solve_is_scipys_dposv_bit_for_bit() -> None:
    from scipy.linalg import lapack

    from myocollab.sim.participant.sharing import _dposv_address, _solve_pd

    rng = np.random.default_rng(8)
    addr = _dposv_address()
    for _ in range(100):
        g = rng.normal(0, 1, (4, 9))
        m = g @ g.T + 1e-5 * np.eye(4)
        rhs = rng.normal(0, 1, 4)
        np.testing.assert_array_equal(_solve_pd(m, rhs, addr), lapack.dposv(m, rhs)[1])
        jac = rng.normal(0, 1, (3, 4))
        np.testing.assert_array_equal(_solve_pd(jac @ jac.T, jac, addr), lapack.dposv(jac @ jac.T, jac)[1])
    # not positive definite: the least-squares fallback
    m = np.diag([1.0, -1.0, 2.0, 3.0])
    np.testing.assert_allclose(_solve_pd(m, np.ones(4), addr), np.linalg.lstsq(m, np.ones(4), rcond=None)[0])
