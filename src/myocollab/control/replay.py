"""Experience replay: one circular buffer, and the partitioned replay of section 3.3.2.

:class:`ReplayBuffer` stores per-axis transitions ``(S, v, r, S', terminal)`` in fixed-size
ring arrays. :class:`PartitionedReplay` keeps one buffer per sub-motion (Accel, RT, Decel,
FA) and samples them evenly: ``T`` transitions from every non-empty partition, so a batch
holds ``T x (number of non-empty partitions)`` (``4T`` once all four hold data; Eq. 27).
A partition holding fewer than ``T`` transitions is sampled with replacement. The ablation
without fuzzy replay uses a single :class:`ReplayBuffer` and draws ``4T`` uniformly
(:meth:`ReplayBuffer.sample_batch`), so both learners see batches of the same size.

Randomness comes only from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from myocollab.control.fuzzy import SubMotion


@dataclass(frozen=True)
class Batch:
    """A sampled batch of per-axis transitions.

    Attributes
    ----------
    state : ndarray, shape (B, S)
        Normalised state ``[F_d, dF_d]``.
    action : ndarray, shape (B,)
        The sampled pre-squash action ``z`` (the speed was ``v_max * tanh(z)``).
    reward : ndarray, shape (B,)
        Per-axis reward ``r[t]`` (Eq. 18).
    next_state : ndarray, shape (B, S)
        Normalised state at ``t + 1``.
    terminal : ndarray of bool, shape (B,)
        True when ``t + 1`` ended the episode by termination (no bootstrap).
    partition : ndarray of int, shape (B,)
        Partition each sample came from (sub-motion; 0 for a single buffer).
    behaviour_logp : ndarray, shape (B,)
        Log-density of ``action`` under the policy that chose it (for off-policy weighting).
    """

    state: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_state: np.ndarray
    terminal: np.ndarray
    partition: np.ndarray
    behaviour_logp: np.ndarray

    def __len__(self) -> int:
        return int(self.reward.shape[0])


class ReplayBuffer:
    """A circular buffer of transitions.

    Parameters
    ----------
    capacity : int
        Maximum number of stored transitions (oldest are overwritten).
    state_dim : int
        Length of the state vector.
    rng : numpy.random.Generator
        Source of sampling randomness.
    """

    def __init__(self, capacity: int, state_dim: int, rng: np.random.Generator) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        if state_dim < 1:
            raise ValueError(f"state_dim must be >= 1, got {state_dim}")
        self.capacity = int(capacity)
        self.state_dim = int(state_dim)
        self.rng = rng
        self._s = np.zeros((capacity, state_dim))
        self._a = np.zeros(capacity)
        self._r = np.zeros(capacity)
        self._s2 = np.zeros((capacity, state_dim))
        self._term = np.zeros(capacity, dtype=bool)
        self._logp = np.zeros(capacity)
        self._next = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(
        self,
        state: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        next_state: np.ndarray,
        terminal: np.ndarray,
        behaviour_logp: np.ndarray | None = None,
    ) -> None:
        """Append a batch of transitions.

        Parameters
        ----------
        state, next_state : array_like, shape (n, S)
        action, reward : array_like, shape (n,)
        terminal : array_like of bool, shape (n,)
        behaviour_logp : array_like, shape (n,), optional
            Log-density of each action under the behaviour policy (0 when omitted).
        """
        s = np.asarray(state, dtype=np.float64).reshape(-1, self.state_dim)
        n = s.shape[0]
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        r = np.asarray(reward, dtype=np.float64).reshape(-1)
        s2 = np.asarray(next_state, dtype=np.float64).reshape(-1, self.state_dim)
        term = np.asarray(terminal, dtype=bool).reshape(-1)
        lp = np.zeros(n) if behaviour_logp is None else np.asarray(behaviour_logp, dtype=np.float64).reshape(-1)
        if not (a.shape[0] == r.shape[0] == s2.shape[0] == term.shape[0] == lp.shape[0] == n):
            raise ValueError(
                f"transition arrays disagree in length: state {n}, action {a.shape[0]}, "
                f"reward {r.shape[0]}, next_state {s2.shape[0]}, terminal {term.shape[0]}, "
                f"behaviour_logp {lp.shape[0]}"
            )
        if n > self.capacity:  # only the newest `capacity` survive
            keep = slice(n - self.capacity, n)
            s, a, r, s2, term, lp = s[keep], a[keep], r[keep], s2[keep], term[keep], lp[keep]
            n = self.capacity
        idx = (self._next + np.arange(n)) % self.capacity
        self._s[idx], self._a[idx], self._r[idx], self._s2[idx], self._term[idx] = s, a, r, s2, term
        self._logp[idx] = lp
        self._next = int((self._next + n) % self.capacity)
        self._size = int(min(self._size + n, self.capacity))

    def _indices(self, n: int) -> np.ndarray:
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return self.rng.integers(0, self._size, size=n)

    def _take(self, idx: np.ndarray, partition: int) -> Batch:
        return Batch(
            self._s[idx].copy(),
            self._a[idx].copy(),
            self._r[idx].copy(),
            self._s2[idx].copy(),
            self._term[idx].copy(),
            np.full(idx.shape[0], partition, dtype=np.int64),
            self._logp[idx].copy(),
        )

    def sample(self, n: int, partition: int = 0) -> Batch:
        """Draw ``n`` transitions uniformly with replacement."""
        if n < 1:
            raise ValueError(f"sample size must be >= 1, got {n}")
        return self._take(self._indices(n), partition)

    def sample_batch(self, per_partition: int) -> Batch:
        """The ablation's batch: ``4 * per_partition`` uniform draws (same size as the partitioned batch)."""
        return self.sample(len(SubMotion) * per_partition)

    def state_dict(self) -> dict[str, Any]:
        """Arrays and counters for saving with ``numpy.savez`` (no pickle)."""
        n = self._size
        order = (np.arange(n) + (self._next - n)) % self.capacity  # oldest first
        return {
            "state": self._s[order],
            "action": self._a[order],
            "reward": self._r[order],
            "next_state": self._s2[order],
            "terminal": self._term[order],
            "behaviour_logp": self._logp[order],
        }

    def load_state_dict(self, d: dict[str, np.ndarray]) -> None:
        """Restore from :meth:`state_dict` (replaces the content)."""
        self._next, self._size = 0, 0
        if np.asarray(d["reward"]).shape[0]:
            self.add(d["state"], d["action"], d["reward"], d["next_state"], d["terminal"], d.get("behaviour_logp"))


class PartitionedReplay:
    """One :class:`ReplayBuffer` per sub-motion, sampled evenly (Eq. 27).

    Parameters
    ----------
    capacity_per_partition : int
        Capacity of each of the four buffers.
    state_dim : int
        Length of the state vector.
    rng : numpy.random.Generator
        Source of sampling randomness (shared by the partitions).
    """

    def __init__(self, capacity_per_partition: int, state_dim: int, rng: np.random.Generator) -> None:
        self.rng = rng
        self.partitions = [ReplayBuffer(capacity_per_partition, state_dim, rng) for _ in SubMotion]

    def __len__(self) -> int:
        return sum(len(p) for p in self.partitions)

    def sizes(self) -> np.ndarray:
        """Number of stored transitions per sub-motion, shape (4,)."""
        return np.array([len(p) for p in self.partitions], dtype=np.int64)

    def add(
        self,
        state: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        next_state: np.ndarray,
        terminal: np.ndarray,
        partition: np.ndarray,
        behaviour_logp: np.ndarray | None = None,
    ) -> None:
        """Append transitions, each to the buffer of its sub-motion ``partition`` (shape (n,) int)."""
        part = np.asarray(partition, dtype=np.int64).reshape(-1)
        if part.size and (part.min() < 0 or part.max() >= len(self.partitions)):
            raise ValueError(f"partition ids must be in [0, {len(self.partitions) - 1}], got {np.unique(part)}")
        s = np.asarray(state, dtype=np.float64).reshape(part.shape[0], -1)
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        r = np.asarray(reward, dtype=np.float64).reshape(-1)
        s2 = np.asarray(next_state, dtype=np.float64).reshape(part.shape[0], -1)
        term = np.asarray(terminal, dtype=bool).reshape(-1)
        lp = np.zeros(part.shape[0]) if behaviour_logp is None else np.asarray(behaviour_logp, dtype=np.float64).reshape(-1)
        if lp.shape[0] != part.shape[0]:
            raise ValueError(f"behaviour_logp has {lp.shape[0]} entries for {part.shape[0]} transitions")
        for p in np.unique(part):
            m = part == p
            self.partitions[int(p)].add(s[m], a[m], r[m], s2[m], term[m], lp[m])

    def sample_batch(self, per_partition: int) -> Batch:
        """``per_partition`` (T) draws from every non-empty partition, concatenated."""
        if per_partition < 1:
            raise ValueError(f"per_partition must be >= 1, got {per_partition}")
        parts = [buf.sample(per_partition, partition=i) for i, buf in enumerate(self.partitions) if len(buf)]
        if not parts:
            raise ValueError("cannot sample from an empty partitioned replay")
        return Batch(*(np.concatenate([getattr(b, f) for b in parts]) for f in Batch.__dataclass_fields__))

    def state_dict(self) -> dict[str, Any]:
        """Flat dict of arrays, keys ``p{i}_{name}``."""
        out: dict[str, Any] = {}
        for i, buf in enumerate(self.partitions):
            for k, v in buf.state_dict().items():
                out[f"p{i}_{k}"] = v
        return out

    def load_state_dict(self, d: dict[str, np.ndarray]) -> None:
        """Restore from :meth:`state_dict`."""
        for i, buf in enumerate(self.partitions):
            keys = ("state", "action", "reward", "next_state", "terminal", "behaviour_logp")
            buf.load_state_dict({k: d[f"p{i}_{k}"] for k in keys if f"p{i}_{k}" in d})
