"""The blindfolded follower of the leader-follower demonstrations (paper section 3.3.2, Figure 5).

A person who cannot see the task and moves where the leader's hand force tells them:
a human-like admittance ``v* = v_max * tanh(F_dz / (D * v_max))`` on the dead-zoned force
``F_dz`` (small forces are not felt), followed by first-order smoothing of time constant
``tau_s`` (a person does not change speed instantly). The speed never exceeds ``v_max`` on any
axis (0.02 m/s, the demonstrations' limit). It satisfies :class:`myocollab.interfaces.Controller`
and doubles as a reference controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from myocollab.config import CONTROL_CYCLE_S, V_MAX_M_S
from myocollab.jit import BufferViews, kernel

__all__ = ["FollowerParams", "HumanFollower"]


_F64 = np.dtype(np.float64)
# Layout of the follower's flat buffer: dead zone (N), D v_max (N), smoothing factor, v_max (m/s),
# tanh argument (3), its tanh (3), smoothed velocity (3, m/s), the clipped command (3, m/s).
_DZ, _SCALE, _ALPHA, _VMAX, _ARG, _TANH, _V, _OUT, _BUF_N = 0, 1, 2, 3, 4, 7, 10, 13, 16


@kernel
def _admittance_arg(f: np.ndarray, buf: np.ndarray) -> None:  # pragma: no cover - numba
    """``buf[_ARG:]`` (3,) = ``sign(f) * max(|f| - dead zone, 0) / (D v_max)`` per axis of the force
    ``f`` (3,) N, all zero when ``f`` is not finite (Python's ``max`` written out: ties keep the first)."""
    x, y, z = f[0], f[1], f[2]
    if not math.isfinite(x + y + z):
        x = y = z = 0.0
    dz, scale = buf[_DZ], buf[_SCALE]
    for i in range(3):
        fi = x if i == 0 else (y if i == 1 else z)
        m = abs(fi) - dz
        m = 0.0 if 0.0 > m else m
        buf[_ARG + i] = math.copysign(m, fi) / scale if fi != 0.0 else 0.0


@kernel
def _smooth_clip(buf: np.ndarray) -> None:  # pragma: no cover - numba
    """First-order smoothing ``v += alpha (v_max tanh - v)`` of ``buf[_V:]`` towards ``v_max * buf[_TANH:]``;
    ``buf[_OUT:]`` receives ``v`` clipped to +-``v_max`` (``min(max(v, -v_max), v_max)``)."""
    alpha, v_max = buf[_ALPHA], buf[_VMAX]
    for i in range(3):
        vi = buf[_V + i] + alpha * (v_max * buf[_TANH + i] - buf[_V + i])
        buf[_V + i] = vi
        lo = -v_max if -v_max > vi else vi
        buf[_OUT + i] = v_max if v_max < lo else lo


@dataclass(frozen=True)
class FollowerParams:
    """Habits of one follower.

    Attributes
    ----------
    damping_n_s_m : float
        Admittance damping D: force per speed at small speeds, N s/m.
    tau_s : float
        Time constant of the speed smoothing, s.
    deadzone_n : float
        Force below which the follower does not move, N.
    v_max_m_s : float
        Per-axis speed limit, m/s.
    """

    damping_n_s_m: float = 550.0
    tau_s: float = 0.15
    deadzone_n: float = 0.4
    v_max_m_s: float = V_MAX_M_S

    def __post_init__(self) -> None:
        if not self.damping_n_s_m > 0:
            raise ValueError(f"FollowerParams.damping_n_s_m must be > 0, got {self.damping_n_s_m}")
        if self.tau_s < 0:
            raise ValueError(f"FollowerParams.tau_s must be >= 0, got {self.tau_s}")
        if self.deadzone_n < 0:
            raise ValueError(f"FollowerParams.deadzone_n must be >= 0, got {self.deadzone_n}")
        if not self.v_max_m_s > 0:
            raise ValueError(f"FollowerParams.v_max_m_s must be > 0, got {self.v_max_m_s}")

    @classmethod
    def sample(cls, seed: int) -> FollowerParams:
        """Habits of follower ``seed``."""
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xF011]))
        return cls(
            damping_n_s_m=float(rng.uniform(450.0, 650.0)),
            tau_s=float(rng.uniform(0.1, 0.25)),
            deadzone_n=float(rng.uniform(0.2, 0.6)),
        )


class HumanFollower(BufferViews):
    """Admittance-with-smoothing follower, a :class:`~myocollab.interfaces.Controller`.

    Parameters
    ----------
    params : FollowerParams, optional
        Follower habits (defaults: D = 550 N s/m, tau = 0.15 s, dead zone 0.4 N).
    dt_s : float
        Control cycle, s.
    """

    def __init__(self, params: FollowerParams | None = None, dt_s: float = CONTROL_CYCLE_S) -> None:
        if not dt_s > 0:
            raise ValueError(f"HumanFollower.dt_s must be > 0, got {dt_s}")
        self.params = params if params is not None else FollowerParams()
        self.dt_s = dt_s
        self._alpha = 1.0 if self.params.tau_s == 0 else 1.0 - math.exp(-dt_s / self.params.tau_s)
        p = self.params
        self._buf = buf = np.zeros(_BUF_N)
        buf[_DZ], buf[_SCALE] = p.deadzone_n, p.damping_n_s_m * p.v_max_m_s
        buf[_ALPHA], buf[_VMAX] = self._alpha, p.v_max_m_s
        self._bind_views()
        self._arg_fn, self._smooth_fn = _admittance_arg.compiled(), _smooth_clip.compiled()

    def _bind_views(self) -> None:
        """The named views of the flat buffer (also after a copy)."""
        buf = self._buf
        self._v = buf[_V:_OUT]  # smoothed velocity, m/s
        self._arg, self._tanh, self._out = buf[_ARG:_TANH], buf[_TANH:_V], buf[_OUT:_BUF_N]

    def reset(self) -> None:
        """Start at rest."""
        self._v[:] = 0.0

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Velocity for the felt force.

        Parameters
        ----------
        force_n : ndarray, shape (3,), N
            Leader's force F_d[t].
        dforce_n : ndarray, shape (3,), N
            Its change per cycle (unused by this follower; part of the Controller protocol).

        Returns
        -------
        ndarray, shape (3,), m/s
            Velocity, within +-v_max per axis.
        """
        # two compiled calls around numpy's tanh, which is kept (its SIMD loop differs from
        # libm's tanh, which compiled code would call, in the last bit)
        f = force_n
        if not (type(f) is np.ndarray and f.dtype is _F64 and f.shape == (3,)):  # (else: converted)
            f = np.asarray(force_n, dtype=np.float64).reshape(3)
        self._arg_fn(f, self._buf)
        np.tanh(self._arg, out=self._tanh)
        self._smooth_fn(self._buf)
        return self._out.copy()
