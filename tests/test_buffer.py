"""Replay buffer D (eq. 22): ring order, capacity, batched add, uniform sampling of the filled part only."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from ddpg_uav.agent.buffer import NStepReplayBatch, ReplayBatch, ReplayBuffer

CPU = torch.device("cpu")


def _rows(start: int, n: int) -> tuple[np.ndarray, ...]:
    """Transitions whose every field encodes its index i, so a sampled row can be checked for consistency."""
    i = np.arange(start, start + n, dtype=np.float64)
    obs = np.stack([i, -i], axis=1)
    act = (i / 1000.0)[:, None]
    rew = 10.0 * i
    nxt = obs + 0.5
    term = i % 3 == 0
    return obs, act, rew, nxt, term


def _stored_ids(buf: ReplayBuffer) -> list[int]:
    return buf.state_dict()["storage"][:, 0].int().tolist()


def test_ring_overwrites_oldest_first_and_capacity_bounds_length() -> None:
    buf = ReplayBuffer(5, 2, 1, CPU, seed=0)
    buf.add(*_rows(0, 3))
    assert len(buf) == 3 and _stored_ids(buf) == [0, 1, 2]
    buf.add(*_rows(3, 4))  # wraps: 3, 4 at the end, 5, 6 overwrite the two oldest
    assert len(buf) == 5 and buf.full
    assert _stored_ids(buf) == [5, 6, 2, 3, 4]
    buf.add(*_rows(7, 1))
    assert _stored_ids(buf) == [5, 6, 7, 3, 4]


def test_batched_add_equals_row_by_row_add_even_beyond_capacity() -> None:
    one_call = ReplayBuffer(5, 2, 1, CPU, seed=0)
    one_call.add(*_rows(0, 2))
    one_call.add(*_rows(2, 12))  # more rows than capacity in one call
    row_by_row = ReplayBuffer(5, 2, 1, CPU, seed=0)
    for i in range(14):
        row_by_row.add(*_rows(i, 1))
    assert torch.equal(one_call.state_dict()["storage"], row_by_row.state_dict()["storage"])
    assert one_call.state_dict()["pos"] == row_by_row.state_dict()["pos"]
    assert _stored_ids(one_call) == [10, 11, 12, 13, 9]


def test_sample_covers_the_filled_part_only_uniformly_with_consistent_rows() -> None:
    buf = ReplayBuffer(1000, 2, 1, CPU, seed=0)
    buf.add(*_rows(0, 10))
    b = buf.sample(20_000)
    assert isinstance(b, ReplayBatch)
    ids = b.observations[:, 0]
    assert set(ids.int().tolist()) == set(range(10))  # never an unfilled (garbage) row
    counts = torch.bincount(ids.long(), minlength=10).float()
    assert counts.min() > 1700 and counts.max() < 2300  # uniform: 2000 each, sd ~42
    torch.testing.assert_close(b.observations[:, 1], -ids)
    torch.testing.assert_close(b.actions[:, 0], ids / 1000.0)
    torch.testing.assert_close(b.rewards, 10.0 * ids)
    torch.testing.assert_close(b.next_observations, b.observations + 0.5)
    torch.testing.assert_close(b.terminations, (ids.long() % 3 == 0).float())


def test_batch_shapes_dtypes_and_device() -> None:
    buf = ReplayBuffer(100, 3, 2, CPU, seed=0)
    rng = np.random.default_rng(0)
    buf.add(
        rng.standard_normal((8, 3)),
        rng.uniform(-1, 1, (8, 2)),
        rng.standard_normal(8),
        rng.standard_normal((8, 3)),
        np.zeros(8, dtype=bool),
    )
    b = buf.sample(16)
    shapes = [(16, 3), (16, 2), (16,), (16, 3), (16,)]
    for t, shape in zip(b, shapes):
        assert tuple(t.shape) == shape and t.dtype == torch.float32 and t.device == CPU


def test_torch_inputs_are_accepted() -> None:
    a = ReplayBuffer(10, 2, 1, CPU, seed=0)
    b = ReplayBuffer(10, 2, 1, CPU, seed=0)
    rows = _rows(0, 4)
    a.add(*rows)
    b.add(*(torch.as_tensor(r) for r in rows))
    assert torch.equal(a.state_dict()["storage"], b.state_dict()["storage"])


def test_sampling_is_reproducible_from_the_seed() -> None:
    bufs = [ReplayBuffer(100, 2, 1, CPU, seed=s) for s in (3, 3, 4)]
    for buf in bufs:
        buf.add(*_rows(0, 50))
    x, y, z = (buf.sample(64).observations for buf in bufs)
    assert torch.equal(x, y) and not torch.equal(x, z)
    gen = torch.Generator().manual_seed(3)
    g_buf = ReplayBuffer(100, 2, 1, CPU, seed=gen)
    g_buf.add(*_rows(0, 50))
    fresh = ReplayBuffer(100, 2, 1, CPU, seed=3)
    fresh.add(*_rows(0, 50))
    assert torch.equal(g_buf.sample(64).observations, fresh.sample(64).observations)


def test_nbytes_is_capacity_times_transition_size() -> None:
    buf = ReplayBuffer(1000, 3, 1, CPU, seed=0)
    assert buf.nbytes == 1000 * (3 + 1 + 1 + 1 + 3) * 4


def test_state_dict_roundtrip_weights_only() -> None:
    buf = ReplayBuffer(8, 2, 1, CPU, seed=0)
    buf.add(*_rows(0, 11))
    buf.sample(4)  # advance the generator
    f = io.BytesIO()
    torch.save(buf.state_dict(), f)
    f.seek(0)
    other = ReplayBuffer(8, 2, 1, CPU, seed=99)
    other.load_state_dict(torch.load(f, weights_only=True))
    assert len(other) == len(buf) and _stored_ids(other) == _stored_ids(buf)
    for x, y in zip(buf.sample(16), other.sample(16)):
        assert torch.equal(x, y)
    other.add(*_rows(11, 1))
    buf.add(*_rows(11, 1))
    assert _stored_ids(other) == _stored_ids(buf)
    with pytest.raises(ValueError, match="capacity must be 9, got 8"):
        ReplayBuffer(9, 2, 1, CPU, seed=0).load_state_dict(buf.state_dict())


def test_bad_input_raises_one_line_value_errors() -> None:
    buf = ReplayBuffer(8, 2, 1, CPU, seed=0)
    with pytest.raises(ValueError, match="empty replay buffer"):
        buf.sample(4)
    obs, act, rew, nxt, term = _rows(0, 3)
    with pytest.raises(ValueError, match="actions must have shape"):
        buf.add(obs, act[:, 0], rew, nxt, term)
    with pytest.raises(ValueError, match="observations and next_observations"):
        buf.add(obs[:, :1], act, rew, nxt, term)
    with pytest.raises(ValueError, match="rewards and terminated"):
        buf.add(obs, act, rew[:2], nxt, term)
    with pytest.raises(ValueError, match="capacity must be >= 1"):
        ReplayBuffer(0, 2, 1, CPU, seed=0)
    with pytest.raises(ValueError, match="seed must be"):
        ReplayBuffer(4, 2, 1, CPU, seed=1.5)  # type: ignore[arg-type]


def test_sample_many_equals_repeated_sample_bit_for_bit() -> None:
    """K batches from one index tensor are the K batches of K sample() calls (the speed path of K updates)."""
    bufs = [ReplayBuffer(500, 2, 1, CPU, seed=3) for _ in range(2)]
    for buf in bufs:
        buf.add(*_rows(0, 300))
    many = bufs[0].sample_many(5, 32)
    one_by_one = [bufs[1].sample(32) for _ in range(5)]
    assert len(many) == 5
    for a, b in zip(many, one_by_one):
        for x, y in zip(a, b):
            assert x.shape == y.shape and torch.equal(x, y)
    assert torch.equal(bufs[0].generator.get_state(), bufs[1].generator.get_state())
    assert bufs[0].sample_many(0, 32) == []
    with pytest.raises(ValueError, match="num_batches must be >= 0"):
        bufs[0].sample_many(-1, 32)


def _nstep_rows(start: int, n: int) -> tuple[np.ndarray, ...]:
    obs, act, rew, nxt, term = _rows(start, n)
    return obs, act, rew, nxt, term, obs + 3.0, 0.9 ** (1 + np.arange(start, start + n) % 3)


@pytest.mark.parametrize("as_torch", [False, True])
def test_nstep_rows_keep_their_bootstrap_state_and_discount(as_torch: bool) -> None:
    buf = ReplayBuffer(64, 2, 1, CPU, seed=0, n_step=True)
    rows = _nstep_rows(0, 40)
    buf.add(*(torch.as_tensor(r) for r in rows) if as_torch else rows)
    assert buf.nbytes == 64 * (3 * 2 + 1 + 3) * 4
    for batch in (buf.sample(32), *buf.sample_many(3, 16)):
        assert isinstance(batch, NStepReplayBatch)
        i = batch.observations[:, 0]
        torch.testing.assert_close(batch.next_observations, batch.observations + 0.5)  # s_{t+1} as before
        torch.testing.assert_close(batch.bootstrap_observations, batch.observations + 3.0)
        torch.testing.assert_close(batch.discounts, torch.tensor(0.9) ** (1 + i % 3))
        torch.testing.assert_close(batch.rewards, 10.0 * i)
    one_step = ReplayBuffer(64, 2, 1, CPU, seed=0)
    one_step.add(*_rows(0, 4))
    assert type(one_step.sample(2)) is ReplayBatch and len(one_step.sample(2)) == 5


def test_nstep_columns_are_required_exactly_where_the_buffer_has_them() -> None:
    with pytest.raises(ValueError, match="pass bootstrap_observations and discounts"):
        ReplayBuffer(8, 2, 1, CPU, seed=0, n_step=True).add(*_rows(0, 2))
    with pytest.raises(ValueError, match="need a buffer made with n_step=True"):
        ReplayBuffer(8, 2, 1, CPU, seed=0).add(*_nstep_rows(0, 2))
    obs, act, rew, nxt, term, boot, disc = _nstep_rows(0, 2)
    with pytest.raises(ValueError, match=r"must have shape \(2, 2\) and \(2,\)"):
        ReplayBuffer(8, 2, 1, CPU, seed=0, n_step=True).add(obs, act, rew, nxt, term, boot[:, :1], disc)
    nstep = ReplayBuffer(8, 2, 1, CPU, seed=0, n_step=True)
    nstep.add(*_nstep_rows(0, 3))
    with pytest.raises(ValueError, match=r"rows hold n-step columns; this run does not use n-step returns"):
        ReplayBuffer(8, 2, 1, CPU, seed=0).load_state_dict(nstep.state_dict())
    restored = ReplayBuffer(8, 2, 1, CPU, seed=0, n_step=True)
    restored.load_state_dict(nstep.state_dict())
    assert torch.equal(restored.state_dict()["storage"], nstep.state_dict()["storage"])
