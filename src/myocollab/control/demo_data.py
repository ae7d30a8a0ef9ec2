"""Demonstrations as the controllers see them: per-axis samples at the control cycle.

Every constant that a controller takes from the demonstrations (fuzzy preset maxima, state
scales, ADC gains, GPRIL training data) is computed from the arrays built here, so the
resampling is written once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from myocollab.config import CONTROL_CYCLE_S


@dataclass(frozen=True)
class DemoSamples:
    """Leader force and follower speed of a set of demonstrations, resampled to the control cycle.

    Attributes
    ----------
    force_n : ndarray, shape (N, 3), N
        Leader force F_d[t].
    dforce_n : ndarray, shape (N, 3), N
        Force change per control cycle (0 at the first sample of every demonstration).
    velocity_m_s : ndarray, shape (N, 3), m/s
        Follower speed V_d[t].
    demo_index : ndarray of int, shape (N,)
        Which demonstration each row came from.
    cycle_s : float
        The control cycle the samples are spaced by, s.
    """

    force_n: np.ndarray
    dforce_n: np.ndarray
    velocity_m_s: np.ndarray
    demo_index: np.ndarray
    cycle_s: float

    def pooled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The three axes stacked into one per-axis sample set: F, dF, v each shape (3N,)."""
        return self.force_n.reshape(-1), self.dforce_n.reshape(-1), self.velocity_m_s.reshape(-1)


def resample_demos(demos: Sequence[Any], cycle_s: float = CONTROL_CYCLE_S) -> DemoSamples:
    """Linearly resample each demonstration (``t``, ``force``, ``velocity``) to ``cycle_s``.

    Parameters
    ----------
    demos : sequence of Demonstration
        Objects with ``t`` (n,) s, ``force`` (n, 3) N and ``velocity`` (n, 3) m/s.
    cycle_s : float
        Output spacing, s.

    Raises
    ------
    ValueError
        No demonstrations, a demonstration shorter than two samples, non-increasing time or
        mismatched shapes (the message names the demonstration index and field).
    """
    if cycle_s <= 0:
        raise ValueError(f"cycle_s must be > 0, got {cycle_s}")
    if len(demos) == 0:
        raise ValueError("no demonstrations given")
    forces, dforces, vels, idx = [], [], [], []
    for i, demo in enumerate(demos):
        t = np.asarray(demo.t, dtype=np.float64).reshape(-1)
        f = np.asarray(demo.force, dtype=np.float64)
        v = np.asarray(demo.velocity, dtype=np.float64)
        if t.size < 2:
            raise ValueError(f"demonstration {i}: needs at least 2 samples, got {t.size}")
        if f.shape != (t.size, 3) or v.shape != (t.size, 3):
            raise ValueError(
                f"demonstration {i}: force {f.shape} and velocity {v.shape} must both be ({t.size}, 3)"
            )
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"demonstration {i}: field t is not strictly increasing")
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(v))):
            raise ValueError(f"demonstration {i}: force or velocity holds NaN/inf")
        tq = np.arange(t[0], t[-1] + 1e-12, cycle_s)
        fq = np.stack([np.interp(tq, t, f[:, k]) for k in range(3)], axis=1)
        vq = np.stack([np.interp(tq, t, v[:, k]) for k in range(3)], axis=1)
        dfq = np.vstack([np.zeros((1, 3)), np.diff(fq, axis=0)])
        forces.append(fq)
        dforces.append(dfq)
        vels.append(vq)
        idx.append(np.full(tq.size, i, dtype=np.int64))
    return DemoSamples(np.vstack(forces), np.vstack(dforces), np.vstack(vels), np.concatenate(idx), float(cycle_s))


def preset_maxima(samples: DemoSamples, quantile: float = 0.95) -> tuple[float, float]:
    """Preset maximum force and force change (Eq. 22's ``b``) from the demonstrations.

    The ``quantile`` of |F| and of |dF| over all axes and samples (robust to spikes).
    Returns ``(force_max_n, dforce_max_n)``.
    """
    from myocollab.control.fuzzy import FuzzySubMotionClassifier

    f, df, _ = samples.pooled()
    c = FuzzySubMotionClassifier.from_forces(f, df, quantile=quantile)
    return c.force_max_n, c.dforce_max_n
