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

from typing import Any

import numpy as np

from myocollab.jit import kernel

#: Penalty weight on the normalised torque balance.
TORQUE_PENALTY: float = 1.0e5



# ---------------------------------------------------------------------------- LAPACK in kernels
# The kernels solve their small SPD systems with LAPACK's dposv, the very routine that
# ``scipy.linalg.lapack.dposv`` calls (scipy's ``cython_lapack``), so the solutions are the same
# bits as the numpy code they replaced. Its address is passed to the kernels as an integer and
# called through a numba intrinsic (a ctypes pointer would make the kernels uncachable).

#: The intrinsic ``_lapack_call(addr, p1, ..., p8)`` (installed by :func:`_dposv_address`).
_lapack_call: Any = None
_DPOSV: list[int] = []


def _dposv_address() -> int:
    """Address of LAPACK ``dposv`` (scipy's); installs :data:`_lapack_call` on first use."""
    global _lapack_call
    if not _DPOSV:
        from llvmlite import ir
        from numba import types
        from numba.extending import get_cython_function_address, intrinsic

        @intrinsic
        def call8(typingctx: Any, addr: Any, p1: Any, p2: Any, p3: Any, p4: Any, p5: Any, p6: Any, p7: Any, p8: Any) -> Any:
            sig = types.void(types.uintp, *([types.uintp] * 8))

            def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
                i8p = ir.IntType(8).as_pointer()
                fnty = ir.FunctionType(ir.VoidType(), [i8p] * 8)
                fptr = builder.inttoptr(args[0], fnty.as_pointer())
                builder.call(fptr, [builder.inttoptr(a, i8p) for a in args[1:]])
                return context.get_dummy_value()

            return sig, codegen

        _lapack_call = call8
        _DPOSV.append(int(get_cython_function_address("scipy.linalg.cython_lapack", "dposv")))
    return _DPOSV[0]


@kernel
def _solve_pd(m: np.ndarray, rhs: np.ndarray, addr: int) -> np.ndarray:  # pragma: no cover - numba
    """Solve ``m x = rhs`` for a small symmetric positive-definite ``m`` (k, k) with LAPACK
    ``dposv`` at ``addr`` (upper triangle, as ``scipy.linalg.lapack.dposv``); ``rhs`` (k,) or
    (k, nrhs). Falls back to least squares (``np.linalg.lstsq``, numpy's rcond) when ``m`` is
    not positive definite. Returns a new array, Fortran-ordered for a 2-D ``rhs``."""
    k = m.shape[0]
    a = m.copy()  # symmetric: its C layout is its Fortran layout
    b = np.asfortranarray(rhs.copy())  # a Fortran-ordered copy (k, nrhs) (LAPACK overwrites it)
    ints = np.empty(4, dtype=np.int32)
    ints[0] = k
    ints[1] = 1 if rhs.ndim == 1 else rhs.shape[rhs.ndim - 1]
    ints[2] = 0
    uplo = np.empty(1, dtype=np.uint8)
    uplo[0] = 85  # "U"
    p = ints.ctypes.data
    _lapack_call(addr, uplo.ctypes.data, p, p + 4, a.ctypes.data, p, b.ctypes.data, p, p + 8)
    if ints[2] != 0:
        return np.asfortranarray(np.linalg.lstsq(np.ascontiguousarray(m), np.ascontiguousarray(rhs), 2.220446049250313e-16 * k)[0])
    return b


@kernel
def _pairwise_block(x: np.ndarray, lo: int, n: int) -> float:  # pragma: no cover - numba
    """numpy's pairwise sum of ``x[lo:lo+n]`` for ``n <= 128`` (8 accumulators)."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += x[i]
        return res
    r0, r1, r2, r3 = x[lo], x[lo + 1], x[lo + 2], x[lo + 3]
    r4, r5, r6, r7 = x[lo + 4], x[lo + 5], x[lo + 6], x[lo + 7]
    i = 8
    while i < n - (n % 8):
        j = lo + i
        r0 += x[j]
        r1 += x[j + 1]
        r2 += x[j + 2]
        r3 += x[j + 3]
        r4 += x[j + 4]
        r5 += x[j + 5]
        r6 += x[j + 6]
        r7 += x[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += x[lo + i]
        i += 1
    return res


# Two halving levels written out: a @kernel cannot call itself (its global name is the Kernel wrapper, not a dispatcher).
@kernel
def _pairwise_2(x: np.ndarray, lo: int, n: int) -> float:  # pragma: no cover - numba
    """numpy's pairwise sum for ``n <= 256`` (one halving above 128)."""
    if n <= 128:
        return _pairwise_block(x, lo, n)
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_block(x, lo, n2) + _pairwise_block(x, lo + n2, n - n2)


@kernel
def _pairwise_sum(x: np.ndarray, lo: int, n: int) -> float:  # pragma: no cover - numba
    """``x[lo:lo+n].sum()`` (1-D, ``n <= 512``) in numpy's pairwise order (8 accumulators in
    blocks of up to 128, halves above), so a kernel's sum equals numpy's ``sum`` bit for bit."""
    if n <= 256:
        return _pairwise_2(x, lo, n)
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_2(x, lo, n2) + _pairwise_2(x, lo + n2, n - n2)


@kernel
def _np_sum(x: np.ndarray) -> float:  # pragma: no cover - numba
    """``float(np.sum(x))`` of a contiguous 1-D array, in numpy's order."""
    return 0.0 + _pairwise_sum(x, 0, x.shape[0])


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




@kernel
def _phi(m: np.ndarray, at: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray, inv_rho: float, psi: np.ndarray) -> float:  # pragma: no cover - numba
    """The dual objective ``phi(m)`` of :func:`solve_sharing_dual` (``psi`` (M,) is scratch)."""
    _psi(np.dot(at, m), lb, ub, psi)
    return 0.5 * inv_rho * np.dot(m, m) - np.dot(b, m) + _np_sum(psi)


@kernel
def _dual_kernel(
    a_mat: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray, rho: float, mu: np.ndarray,
    max_iter: int, tol: float, addr: int, x_out: np.ndarray,
) -> int:  # pragma: no cover - compiled by numba (tested through solve_sharing_dual)
    """:func:`solve_sharing_dual` in one compiled call: ``mu`` (K,) is the warm start and
    receives the dual variable, ``x_out`` (M,) the solution; returns the iterations. The same
    operations in the same order as the numpy iteration it replaced (BLAS products through
    ``np.dot``, numpy's pairwise sum, LAPACK ``dposv`` at ``addr``), hence the same bits."""
    k = b.shape[0]
    nm = lb.shape[0]
    inv_rho = 1.0 / rho
    reg_d = 1.0 / rho  # the diagonal of I / rho
    at = a_mat.T
    psi = np.empty(nm)
    s = np.dot(at, mu)
    x = np.minimum(np.maximum(s, lb), ub)
    below = s <= lb
    above = s >= ub
    free = ~(below | above)
    grad = mu * inv_rho + np.dot(a_mat, x) - b
    val = 0.0
    have_val = False
    for it in range(1, max_iter + 1):
        if np.dot(grad, grad) < tol:
            x_out[:] = x
            return it - 1
        nf = 0
        for i in range(nm):
            if free[i]:
                nf += 1
        af = np.empty((k, nf))
        c = 0
        for i in range(nm):
            if free[i]:
                af[:, c] = a_mat[:, i]
                c += 1
        mat = np.dot(af, af.T)
        for i in range(k):
            for j in range(k):
                mat[i, j] = (reg_d if i == j else 0.0) + mat[i, j]
        step = _solve_pd(mat, -grad, addr)
        t = 1.0
        new_mu = mu + step
        s = np.dot(at, new_mu)
        new_below = s <= lb
        new_above = s >= ub
        same_piece = True
        for i in range(nm):
            if new_below[i] != below[i] or new_above[i] != above[i]:
                same_piece = False
                break
        new_val = 0.0
        if not same_piece:
            # The step crosses a kink of phi: backtrack (Armijo) on the convex dual.
            if not have_val:
                val = _phi(mu, at, b, lb, ub, inv_rho, psi)
            slope = np.dot(grad, step)
            for _ in range(40):
                new_val = _phi(new_mu, at, b, lb, ub, inv_rho, psi)
                if new_val <= val + 1e-4 * t * slope:
                    break
                t *= 0.5
                new_mu = mu + t * step
            if t != 1.0:
                s = np.dot(at, new_mu)
                new_below = s <= lb
                new_above = s >= ub
        mu[:] = new_mu
        val = new_val
        have_val = not same_piece
        x = np.minimum(np.maximum(s, lb), ub)
        grad = mu * inv_rho + np.dot(a_mat, x) - b
        if same_piece:
            x_out[:] = x
            return it  # same quadratic piece: the Newton step was exact
        below = new_below
        above = new_above
        free = ~(new_below | new_above)
    x_out[:] = x
    return max_iter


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
    a = np.ascontiguousarray(a_mat, dtype=np.float64)
    mu = np.zeros(b.shape[0]) if mu0 is None else np.array(mu0, dtype=np.float64)
    x = np.empty(lb.shape[0])
    addr = _dposv_address()  # before compiling: installs the LAPACK intrinsic
    it = _dual_kernel.compiled()(
        a, np.ascontiguousarray(b, dtype=np.float64), np.ascontiguousarray(lb, dtype=np.float64),
        np.ascontiguousarray(ub, dtype=np.float64), float(rho), mu, int(max_iter), float(tol), addr, x,
    )
    return x, mu, int(it)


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
    j = np.asarray(jac, dtype=np.float64)
    addr = _dposv_address()  # before compiling: installs the LAPACK intrinsic
    return _solve_pd.compiled()(j @ j.T, j, addr)  # type: ignore[no-any-return]


@kernel
def _sharing_kernel(
    jac: np.ndarray, r: np.ndarray, fa: np.ndarray, fp: np.ndarray, tg: np.ndarray, force: np.ndarray,
    cocontraction: float, a_min: np.ndarray, ones: np.ndarray, rho: float, mu: np.ndarray, addr: int,
    a_out: np.ndarray, map_out: np.ndarray,
) -> float:  # pragma: no cover - compiled by numba (tested through MuscleSharing.solve)
    """:meth:`MuscleSharing.solve` in one compiled call: activations into ``a_out`` (M,), the
    warm-start dual ``mu`` (K,) updated in place; returns the effort (same operations and order).
    A ``map_out`` of shape (3, K) (Fortran order) also receives :func:`force_map` of ``jac``."""
    a_mat = r * fa  # (4, M): torque per unit activation
    demand = np.dot(jac.T, force) + tg - np.dot(r, fp)
    k, nm = a_mat.shape
    cap_abs = np.empty(k)
    cap = np.empty(k)
    row_abs = np.empty(nm)
    for i in range(k):
        for j in range(nm):
            row_abs[j] = abs(a_mat[i, j])
        cap_abs[i] = _np_sum(row_abs) + 1e-9  # cap_pos + cap_neg
        d = demand[i]
        sg = 1.0 if d > 0.0 else (-1.0 if d < 0.0 else (0.0 if d == 0.0 else d))
        cap[i] = 0.5 * (cap_abs[i] + sg * _np_sum(a_mat[i]))  # capacity in the demanded direction
    scale = 2.0 / cap_abs
    effort = np.max(np.abs(demand) / (cap + 1e-9))
    kappa = min(max(cocontraction, 0.0), 0.5)
    floor = np.minimum(a_min + kappa * min(effort, 1.0), 0.6)
    scaled = np.empty((k, nm))
    for i in range(k):
        for j in range(nm):
            scaled[i, j] = a_mat[i, j] * scale[i]
    _dual_kernel(scaled, demand * scale, floor, ones, rho, mu, 50, 1e-12, addr, a_out)
    if map_out.shape[0] == jac.shape[0]:
        map_out[:, :] = _solve_pd(np.dot(jac, jac.T), jac, addr)
    return effort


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
        self._mu = np.zeros(0)
        self._no_map = np.zeros((0, 0), order="F")
        self._addr = _dposv_address()
        self._kernel = _sharing_kernel.compiled()
        self.reset()

    def reset(self) -> None:
        """Forget the warm start (the dual variable restarts at zero)."""
        self._mu = np.zeros(0)

    def solve(
        self,
        jac: np.ndarray,
        moment_arms: np.ndarray,
        f_active_max: np.ndarray,
        f_passive: np.ndarray,
        tau_gravity: np.ndarray,
        hand_force_n: np.ndarray,
        cocontraction: float,
        force_map_out: np.ndarray | None = None,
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
        force_map_out : ndarray, shape (3, K), Fortran order, optional
            Receives :func:`force_map` of ``jac`` (``J^{-T}``) computed in the same call.

        Returns
        -------
        a : ndarray, shape (M,)
            Activations in ``[a_floor, 1]``.
        effort : float
            Demanded torque over the capacity of the most loaded joint, in [0, inf)
            (> 1 means infeasible: the least-squares compromise is returned).
        """
        a = np.empty(self.n_muscles)
        if self._mu.shape[0] != moment_arms.shape[0]:
            self._mu = np.zeros(moment_arms.shape[0])
        effort = self._kernel(
            _f64(jac), _f64(moment_arms), _f64(f_active_max), _f64(f_passive), _f64(tau_gravity),
            _f64(hand_force_n), float(cocontraction), self.a_min, self._ones, self.torque_penalty, self._mu,
            self._addr, a, self._no_map if force_map_out is None else force_map_out,
        )
        return a, float(effort)


def _f64(x: np.ndarray) -> np.ndarray:
    """``x`` as a C-contiguous float64 array (itself when it already is one)."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.flags.c_contiguous:
        return x
    return np.ascontiguousarray(x, dtype=np.float64)
