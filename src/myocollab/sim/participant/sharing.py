"""Muscle sharing by static optimisation, and the force a set of activations produces (Eq. 3).

Given the posture terms of an :class:`~.base.ArmModel` and a demanded hand force ``F`` (the
force the hand exerts on the handle, robot base frame), find activations ``a`` with

    min  sum_i a_i^2  +  rho * || D (R (a * Fmax + Fp) - J^T F - tau_g) ||^2
    s.t. a_floor <= a <= 1,

i.e. the classic minimum-squared-activation criterion (Crowninshield & Brand 1981) with the
joint-torque balance ``R(q) (a * Fmax + Fp) = J(q)^T F + tau_g(q)`` imposed as a stiff quadratic
penalty (``rho`` = 1e5 on torques normalised by each joint's capacity ``D``): when the demand is
feasible the balance holds to ~1e-4 of joint capacity, and when it is not (too strong a push)
the solver returns the least-squares compromise instead of failing. Co-contraction enters
through the lower bound ``a_floor = a_min + kappa * effort``, where ``effort`` in [0, 1] is
the demanded torque over the capacity of the most loaded joint: antagonists stay active in
proportion to how hard the person pushes, and the agonists work against them.

The force the person actually produces is computed back from the activations by Eq. 3 of
the paper, ``F = J^{-T} (R F_msc - tau_g)`` with ``F_msc = a * Fmax + Fp`` and ``J^{-T}`` the
pseudo-inverse of ``J^T`` (4 joints, 3 force axes).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from myocollab.jit import kernel

#: Penalty weight on the normalised torque balance.
TORQUE_PENALTY: float = 1.0e5


def _solve_pd(m: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``m x = rhs`` for a small symmetric positive-definite ``m`` (LAPACK posv)."""
    _, x, info = lapack.dposv(m, rhs)
    if info != 0:
        return np.linalg.lstsq(m, rhs, rcond=None)[0]
    return np.asarray(x)


@kernel
def _psi(s: np.ndarray, lb: np.ndarray, ub: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = Psi_i(s_i)`` of :func:`solve_sharing_dual`'s dual, each as numpy computes it.

    ``Psi_i(s) = s lb_i - lb_i^2 / 2`` below ``lb_i``, ``s ub_i - ub_i^2 / 2`` above ``ub_i``,
    ``s^2 / 2`` between (NaN gives NaN), in numpy's operation order (IEEE, no contraction), so
    ``out`` equals the ``np.where`` expression it replaces bit for bit (tested) and the solver's
    line-search decisions, hence the synthesised EMG, are unchanged. All shape (M,).
    """
    for i in range(s.shape[0]):
        si = s[i]
        if si < lb[i]:
            out[i] = si * lb[i] - 0.5 * lb[i] * lb[i]
        elif si > ub[i]:
            out[i] = si * ub[i] - 0.5 * ub[i] * ub[i]
        else:
            out[i] = 0.5 * si * si


_REG: dict[tuple[int, float], np.ndarray] = {}


def _regulariser(k: int, rho: float) -> np.ndarray:
    """``I / rho`` (cached, read-only)."""
    reg = _REG.get((k, rho))
    if reg is None:
        reg = np.eye(k) / rho
        reg.setflags(write=False)
        if len(_REG) < 64:
            _REG[(k, rho)] = reg
    return reg


def solve_sharing_dual(
    a_mat: np.ndarray,
    b: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    rho: float,
    mu0: np.ndarray | None = None,
    max_iter: int = 50,
    tol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Minimise ``sum_i x_i^2 + rho * ||A x - b||^2`` subject to ``lb <= x <= ub``.

    Solved in the dual: at the optimum ``x = clip(A^T mu, lb, ub)`` with
    ``mu = rho (b - A x)``, i.e. ``mu`` minimises the convex, piecewise-quadratic function
    ``phi(mu) = |mu|^2 / (2 rho) - b^T mu + sum_i Psi_i((A^T mu)_i)`` whose gradient is
    ``mu / rho + A clip(A^T mu, lb, ub) - b``. A semi-smooth Newton iteration with Armijo
    backtracking on ``phi`` needs only K x K solves (K = 4 joints, not M muscles) and, warm
    started from the previous ``mu``, one to three of them per call.

    Parameters
    ----------
    a_mat : ndarray, shape (K, M)
    b : ndarray, shape (K,)
    lb, ub : ndarray, shape (M,)
        Bounds with ``lb <= ub``.
    rho : float
        Penalty weight (> 0).
    mu0 : ndarray, shape (K,), optional
        Warm start of the dual variable.
    max_iter : int
        Bound on Newton iterations.
    tol : float
        Stop when the squared gradient norm falls below it.

    Returns
    -------
    x : ndarray, shape (M,)
    mu : ndarray, shape (K,)
        The dual variable (pass it back as ``mu0`` next time).
    iterations : int
    """
    k = b.shape[0]
    mu = np.zeros(k) if mu0 is None else np.array(mu0, dtype=np.float64)
    reg = _regulariser(k, rho)
    inv_rho = 1.0 / rho
    at = a_mat.T

    psi_kernel = _psi.compiled()
    psi = np.empty(lb.shape[0])
    add_reduce = np.add.reduce  # what psi.sum() calls, without its Python wrapper

    def phi(m: np.ndarray) -> float:
        psi_kernel(at @ m, lb, ub, psi)
        return 0.5 * inv_rho * float(m @ m) - float(b @ m) + float(add_reduce(psi))

    s = at @ mu
    x = np.minimum(np.maximum(s, lb), ub)
    below, above = s <= lb, s >= ub
    key = below.tobytes() + above.tobytes()
    free = ~(below | above)
    grad = mu * inv_rho + a_mat @ x - b
    val: float | None = None  # phi(mu), computed only when a line search needs it
    for it in range(1, max_iter + 1):
        if float(grad @ grad) < tol:
            return x, mu, it - 1
        af = a_mat[:, free]
        step = _solve_pd(reg + af @ af.T, -grad)
        t = 1.0
        new_mu = mu + step
        s = at @ new_mu
        new_below, new_above = s <= lb, s >= ub
        new_key = new_below.tobytes() + new_above.tobytes()
        same_piece = new_key == key
        new_val: float | None = None
        if not same_piece:
            # The step crosses a kink of phi: backtrack (Armijo) on the convex dual.
            if val is None:
                val = phi(mu)
            slope = float(grad @ step)
            for _ in range(40):
                new_val = phi(new_mu)
                if new_val <= val + 1e-4 * t * slope:
                    break
                t *= 0.5
                new_mu = mu + t * step
            if t != 1.0:
                s = at @ new_mu
                new_below, new_above = s <= lb, s >= ub
                new_key = new_below.tobytes() + new_above.tobytes()
        mu = new_mu
        val = new_val
        x = np.minimum(np.maximum(s, lb), ub)
        grad = mu * inv_rho + a_mat @ x - b
        if same_piece:
            return x, mu, it  # same quadratic piece: the Newton step was exact
        key = new_key
        free = ~(new_below | new_above)
    return x, mu, max_iter


def produced_force(
    jac: np.ndarray, moment_arms: np.ndarray, muscle_force_n: np.ndarray, tau_gravity: np.ndarray
) -> np.ndarray:
    """Hand force produced by muscle forces, Eq. 3: ``F = J^{-T} (R F_msc - tau_g)``.

    Parameters
    ----------
    jac : ndarray, shape (3, 4), m/rad
    moment_arms : ndarray, shape (4, M), m
    muscle_force_n : ndarray, shape (M,) or (n, M), N
    tau_gravity : ndarray, shape (4,), N m

    Returns
    -------
    ndarray, shape (3,) or (n, 3), N
        Least-squares solution of ``J^T F = R F_msc - tau_g`` (the swivel component of the
        torque, which the hand cannot pass to the handle, is dropped).
    """
    pinv_jt = force_map(jac)
    tau = np.asarray(muscle_force_n) @ moment_arms.T - tau_gravity
    return tau @ pinv_jt.T


def force_map(jac: np.ndarray) -> np.ndarray:
    """``J^{-T}`` as the pseudo-inverse of ``J^T``: shape (3, 4), ``(J J^T)^{-1} J``."""
    return _solve_pd(jac @ jac.T, jac)


class MuscleSharing:
    """Static-optimisation muscle sharing with co-contraction, warm-started between calls.

    Parameters
    ----------
    n_muscles : int
        M.
    a_min : ndarray, shape (M,)
        Resting activation floor per muscle.
    torque_penalty : float
        ``rho`` of the module docstring.
    """

    def __init__(self, n_muscles: int, a_min: np.ndarray, torque_penalty: float = TORQUE_PENALTY) -> None:
        self.n_muscles = n_muscles
        self.a_min = np.asarray(a_min, dtype=np.float64)
        if self.a_min.shape != (n_muscles,) or np.any(self.a_min < 0) or np.any(self.a_min >= 1):
            raise ValueError(f"a_min must have shape ({n_muscles},) with values in [0, 1), got {self.a_min}")
        self.torque_penalty = float(torque_penalty)
        self._ones = np.ones(n_muscles)
        self.reset()

    def reset(self) -> None:
        """Forget the warm start."""
        self._mu: np.ndarray | None = None
    def solve(
        self,
        jac: np.ndarray,
        moment_arms: np.ndarray,
        f_active_max: np.ndarray,
        f_passive: np.ndarray,
        tau_gravity: np.ndarray,
        hand_force_n: np.ndarray,
        cocontraction: float,
    ) -> tuple[np.ndarray, float]:
        """Activations for a demanded hand force.

        Parameters
        ----------
        jac : ndarray, shape (3, 4), m/rad
        moment_arms : ndarray, shape (4, M), m
        f_active_max, f_passive : ndarray, shape (M,), N
        tau_gravity : ndarray, shape (4,), N m
        hand_force_n : ndarray, shape (3,), N
            Force the hand should exert on the handle, robot base frame.
        cocontraction : float
            ``kappa``: extra activation floor per unit effort, in [0, 0.5].

        Returns
        -------
        a : ndarray, shape (M,)
            Activations in ``[a_floor, 1]``.
        effort : float
            Demanded torque over the capacity of the most loaded joint, in [0, inf)
            (> 1 means infeasible: the least-squares compromise is returned).
        """
        a_mat = moment_arms * f_active_max  # (4, M): torque per unit activation
        demand = jac.T @ hand_force_n + tau_gravity - moment_arms @ f_passive
        cap_abs = np.abs(a_mat).sum(axis=1) + 1e-9  # cap_pos + cap_neg
        cap = 0.5 * (cap_abs + np.sign(demand) * a_mat.sum(axis=1))  # capacity in the demanded direction
        scale = 2.0 / cap_abs
        effort = float(np.max(np.abs(demand) / (cap + 1e-9)))
        kappa = min(max(cocontraction, 0.0), 0.5)
        floor = np.minimum(self.a_min + kappa * min(effort, 1.0), 0.6)
        a, self._mu, _ = solve_sharing_dual(
            a_mat * scale[:, None], demand * scale, floor, self._ones, self.torque_penalty, self._mu
        )
        return a, effort
