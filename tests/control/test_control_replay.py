"""Replay buffers: capacity, even sampling over sub-motions, seeding, round trip."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.control.replay import PartitionedReplay, ReplayBuffer


def _fill(buf: ReplayBuffer, n: int, start: int = 0) -> None:
    k = np.arange(start, start + n, dtype=float)
    buf.add(np.stack([k, -k], 1), k, 10 * k, np.stack([k + 1, -k], 1), k % 2 == 0)


def test_ring_buffer_overwrites_oldest_and_keeps_fields_aligned() -> None:
    buf = ReplayBuffer(5, 2, np.random.default_rng(0))
    _fill(buf, 3)
    _fill(buf, 4, start=3)  # 7 added, capacity 5 -> 2..6 remain
    assert len(buf) == 5
    d = buf.state_dict()
    np.testing.assert_array_equal(d["action"], [2, 3, 4, 5, 6])
    b = buf.sample(200)
    np.testing.assert_array_equal(b.reward, 10 * b.action)
    np.testing.assert_array_equal(b.state[:, 0], b.action)
    np.testing.assert_array_equal(b.next_state[:, 0], b.action + 1)
    np.testing.assert_array_equal(b.terminal, b.action % 2 == 0)
    assert set(np.unique(b.action)) <= {2.0, 3.0, 4.0, 5.0, 6.0}
    # adding more than capacity at once keeps the newest
    _fill(buf, 12, start=100)
    np.testing.assert_array_equal(buf.state_dict()["action"], np.arange(107, 112))


def test_buffer_validation() -> None:
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, 2, np.random.default_rng(0))
    buf = ReplayBuffer(4, 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match="empty"):
        buf.sample(1)
    with pytest.raises(ValueError, match="disagree"):
        buf.add(np.zeros((2, 2)), np.zeros(3), np.zeros(2), np.zeros((2, 2)), np.zeros(2))


def test_partitioned_sampling_is_even_even_when_partitions_are_unbalanced() -> None:
    rep = PartitionedReplay(1000, 2, np.random.default_rng(1))
    part = np.array([0] * 500 + [1] * 20 + [2] * 3 + [3] * 1)
    n = part.size
    rep.add(np.zeros((n, 2)), part.astype(float), np.zeros(n), np.zeros((n, 2)), np.zeros(n, bool), part)
    np.testing.assert_array_equal(rep.sizes(), [500, 20, 3, 1])
    b = rep.sample_batch(16)
    assert len(b) == 64
    np.testing.assert_array_equal(np.bincount(b.partition, minlength=4), [16, 16, 16, 16])
    np.testing.assert_array_equal(b.action, b.partition)  # each sample came from its own partition
    # a missing partition is skipped: batch is T x non-empty partitions
    rep2 = PartitionedReplay(10, 2, np.random.default_rng(1))
    rep2.add(np.zeros((2, 2)), np.zeros(2), np.zeros(2), np.zeros((2, 2)), np.zeros(2, bool), np.array([1, 3]))
    assert len(rep2.sample_batch(5)) == 10
    with pytest.raises(ValueError, match="partition ids"):
        rep2.add(np.zeros((1, 2)), np.zeros(1), np.zeros(1), np.zeros((1, 2)), np.zeros(1, bool), np.array([4]))


def test_single_buffer_ablation_draws_the_same_batch_size() -> None:
    buf = ReplayBuffer(100, 2, np.random.default_rng(0))
    _fill(buf, 50)
    assert len(buf.sample_batch(16)) == 64


def test_seeded_sampling_repeats_and_differs() -> None:
    def draw(seed: int) -> np.ndarray:
        rep = PartitionedReplay(100, 2, np.random.default_rng(seed))
        part = np.arange(40) % 4
        rep.add(np.zeros((40, 2)), np.arange(40.0), np.zeros(40), np.zeros((40, 2)), np.zeros(40, bool), part)
        return rep.sample_batch(8).action

    np.testing.assert_array_equal(draw(3), draw(3))
    assert not np.array_equal(draw(3), draw(4))


def test_partitioned_state_dict_round_trip() -> None:
    rep = PartitionedReplay(8, 2, np.random.default_rng(0))
    part = np.arange(30) % 4
    rep.add(np.random.default_rng(1).normal(size=(30, 2)), np.arange(30.0), np.arange(30.0), np.zeros((30, 2)), part == 0, part)
    d = rep.state_dict()
    rep2 = PartitionedReplay(8, 2, np.random.default_rng(0))
    rep2.load_state_dict({k: np.asarray(v) for k, v in d.items()})
    np.testing.assert_array_equal(rep2.sizes(), rep.sizes())
    for k, v in rep2.state_dict().items():
        np.testing.assert_array_equal(v, d[k])
