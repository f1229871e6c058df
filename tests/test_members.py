"""Members side by side (``ddpg_uav.agent.members``): each member is the single DDPG agent of its seed.

The reference is always a plain ``DDPG`` of the member's seed through autograd (``agent.gradients=autograd``) with
torch's own kernels (``agent.onednn_min_width=null``), fed the same minibatches.

Tolerance. The batched products sum in another order than the single agent's plain ones, so one update differs by
float32 rounding (~1e-8 on these weights); 100 Adam steps carry that to ~1e-6 (measured: at most 1.5e-6 over seeds
0-4 at [64, 64] here). ``ATOL`` = 1e-5 leaves a margin, far below what a wrong gradient, a shared moment or a
missed target update does (the weights then part by ~lr = 1e-4..1e-3 from the first step on). Float32 alone can
do more where Adam normalises a gradient at rounding-noise level (a ReLU unit at its kink: its step is then +-lr
whatever the sign): for those seeds a single agent started one ulp off its own initial weights parts from itself
by as much (~1e-3 in 100 steps on seeds 100-104). So the long test allows the larger of ``ATOL`` and 4x that
one-ulp drift, measured in the same test.
"""

from __future__ import annotations

import dataclasses
import io
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import torch

from ddpg_uav.agent import DDPG, AgentConfig, NStepReplayBatch, ReplayBatch, ResearchExtras
from ddpg_uav.agent.members import Members, MembersMetrics, stack_batches, unsupported_options
from ddpg_uav.errors import ConfigError

CPU = torch.device("cpu")
OBS, ACT = 3, 1
ATOL = 1e-5


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    """One torch thread (conftest puts the process's count back): on a shared two-core box two threads per small
    product wait on each other, ~20x slower here."""
    torch.set_num_threads(1)


def _config(**overrides: Any) -> AgentConfig:
    return AgentConfig(**{"hidden_sizes": [64, 64], "batch_size": 256, "buffer_size": 10_000, **overrides})


def _reference(cfg: AgentConfig) -> AgentConfig:
    return dataclasses.replace(cfg, gradients="autograd", onednn_min_width=None)


def _batches(gen: torch.Generator, n: int, size: int = 256, n_step: bool = False) -> list[Any]:
    """``n`` random minibatches (1 row in 10 terminal); n-step ones with discounts gamma^m, m in 1..3."""
    out: list[Any] = []
    for _ in range(n):
        fields = [
            torch.randn(size, OBS, generator=gen),
            torch.rand(size, ACT, generator=gen) * 2 - 1,
            torch.randn(size, generator=gen),
            torch.randn(size, OBS, generator=gen),
            (torch.rand(size, generator=gen) < 0.1).float(),
        ]
        if n_step:
            m = torch.randint(1, 4, (size,), generator=gen).float()
            out.append(NStepReplayBatch(*fields, torch.randn(size, OBS, generator=gen), 0.99**m))
        else:
            out.append(ReplayBatch(*fields))
    return out


def _tensors(state: Any, prefix: str = "") -> Iterator[tuple[str, torch.Tensor]]:
    """(path, tensor) of every tensor in a nested state dict."""
    if isinstance(state, torch.Tensor):
        yield prefix, state
    elif isinstance(state, dict):
        for key, value in state.items():
            yield from _tensors(value, f"{prefix}/{key}")
    elif isinstance(state, (list, tuple)):
        for i, value in enumerate(state):
            yield from _tensors(value, f"{prefix}/{i}")


def _max_difference(a: dict[str, Any], b: dict[str, Any]) -> float:
    ta, tb = dict(_tensors(a)), dict(_tensors(b))
    assert ta.keys() == tb.keys()
    return max(float((ta[k].double() - tb[k].double()).abs().max()) if ta[k].numel() else 0.0 for k in ta)


def _one_ulp_up(agent: DDPG) -> None:
    with torch.no_grad():
        for net, target in ((agent.actor, agent.actor_target), (agent.critic, agent.critic_target)):
            for p, t in zip(net.parameters(), target.parameters()):
                p.copy_(torch.nextafter(p, torch.full_like(p, np.inf)))
                t.copy_(p)


def _assert_same_layout(a: Any, b: Any, path: str = "") -> None:
    """Same keys, nesting, tensor shapes and dtypes, and equal plain values (except tensors' contents)."""
    assert type(a) is type(b), path
    if isinstance(a, torch.Tensor):
        assert (a.shape, a.dtype, a.device) == (b.shape, b.dtype, b.device), path
    elif isinstance(a, dict):
        assert list(a.keys()) == list(b.keys()), path
        for key in a:
            _assert_same_layout(a[key], b[key], f"{path}/{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same_layout(x, y, f"{path}/{i}")
    else:
        assert a == b, path


@pytest.mark.parametrize(
    "overrides",
    [
        {"gradients": "auto"},
        {"gradients": "autograd"},
        {"gradients": "auto", "extras": ResearchExtras(smooth_temporal=0.05)},
    ],
    ids=["auto", "autograd", "caps-temporal"],
)
def test_five_members_follow_their_single_agents_for_100_updates(overrides: dict[str, Any]) -> None:
    cfg = _config(**overrides)
    seeds = [0, 1, 2, 3, 4]
    members = Members(OBS, ACT, cfg, CPU, seeds)
    singles = [DDPG(OBS, ACT, _reference(cfg), CPU, s) for s in seeds]
    nudged = [DDPG(OBS, ACT, _reference(cfg), CPU, s) for s in seeds]
    for agent in nudged:
        _one_ulp_up(agent)
    gen = torch.Generator().manual_seed(0)
    for step in range(100):
        batches = _batches(gen, len(seeds))
        metrics = members.update(stack_batches(batches))
        single_metrics = [agent.update(b) for agent, b in zip(singles, batches)]
        for agent, b in zip(nudged, batches):
            agent.update(b)
        if step == 0:
            for k, m in enumerate(single_metrics):
                for ours, theirs in zip(metrics.of(k), m):
                    assert float(ours) == pytest.approx(float(theirs), rel=1e-5, abs=1e-7)
    for k, (single, near) in enumerate(zip(singles, nudged)):
        ours, theirs = members.member_state_dict(k), single.state_dict()
        allowed = max(ATOL, 4 * _max_difference(near.state_dict(), theirs))
        assert _max_difference(ours, theirs) <= allowed, f"member {k}"
        assert [s["step"].item() for s in ours["critic_optimizer"]["state"].values()] == [100.0] * 6


@pytest.mark.parametrize(
    "overrides",
    [
        {"action_input": "second", "activation": "tanh"},
        {"max_grad_norm": 0.05, "weight_decay": 1e-2},
        {"activation": "elu"},  # no hand-derived passes: autograd through the batched forward
        {"hidden_sizes": [32, 48, 16], "gamma": 0.9, "tau": 0.1, "actor_lr": 1e-3},
        {"extras": ResearchExtras(n_steps=3)},
    ],
    ids=["second-tanh", "clip-decay", "elu", "three-layers", "n-step"],
)
def test_members_follow_single_agents_under_options(overrides: dict[str, Any]) -> None:
    cfg = _config(**overrides)
    seeds = [7, 8, 9]
    members = Members(OBS, ACT, cfg, CPU, seeds)
    singles = [DDPG(OBS, ACT, _reference(cfg), CPU, s) for s in seeds]
    gen = torch.Generator().manual_seed(1)
    for _ in range(20):
        batches = _batches(gen, len(seeds), n_step=cfg.extras.n_steps > 1)
        members.update(stack_batches(batches))
        for agent, b in zip(singles, batches):
            agent.update(b)
    for k, single in enumerate(singles):
        assert _max_difference(members.member_state_dict(k), single.state_dict()) <= ATOL


def test_members_start_as_the_single_agents_of_their_seeds_exactly() -> None:
    cfg = _config()
    members = Members(OBS, ACT, cfg, CPU, [3, 4])
    for k, seed in enumerate([3, 4]):
        single = DDPG(OBS, ACT, cfg, CPU, seed)
        ours, theirs = dict(_tensors(members.member_state_dict(k))), dict(_tensors(single.state_dict()))
        assert ours.keys() == theirs.keys()
        assert all(torch.equal(ours[key], theirs[key]) for key in ours)
        actor = members.member_actor(k)
        assert all(torch.equal(p, q) for p, q in zip(actor.parameters(), single.actor.parameters()))


def test_from_agents_takes_the_agents_as_they_are() -> None:
    cfg = _config()
    agents = [DDPG(OBS, ACT, cfg, CPU, s) for s in (0, 1)]
    for agent, batch in zip(agents, _batches(torch.Generator().manual_seed(2), 2)):
        agent.update(batch)
    members = Members.from_agents(agents)
    for k, agent in enumerate(agents):
        assert _max_difference(members.member_state_dict(k), agent.state_dict()) == 0.0
    with pytest.raises(ValueError, match="member 1's agent differs"):
        Members.from_agents([agents[0], DDPG(OBS, ACT, _config(tau=0.1), CPU, 1)])


def test_one_member_has_the_single_agents_checkpoint_layout() -> None:
    cfg = _config()
    members = Members(OBS, ACT, cfg, CPU, [5])
    single = DDPG(OBS, ACT, cfg, CPU, 5)
    for batch in _batches(torch.Generator().manual_seed(3), 3):
        members.update(stack_batches([batch]))
        single.update(batch)
    state = members.member_state_dict(0)
    _assert_same_layout(state, single.state_dict())
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    loaded = torch.load(buffer, weights_only=True)  # a single run's checkpoint: plain data and tensors
    other = DDPG(OBS, ACT, cfg, CPU, 99)
    other.load_state_dict(loaded)
    assert _max_difference(other.state_dict(), state) == 0.0


@pytest.mark.parametrize("gradients", ["auto", "autograd"])
def test_a_stopped_member_does_not_move_and_the_others_go_on(gradients: str) -> None:
    cfg = _config(max_grad_norm=1.0, gradients=gradients)
    seeds = [10, 11, 12]
    members = Members(OBS, ACT, cfg, CPU, seeds)
    singles = [DDPG(OBS, ACT, _reference(cfg), CPU, s) for s in seeds]
    gen = torch.Generator().manual_seed(4)

    def step(active: list[int]) -> MembersMetrics:
        batches = _batches(gen, len(active))
        for k, b in zip(active, batches):
            singles[k].update(b)
        return members.update(stack_batches(batches))

    for _ in range(3):
        step([0, 1, 2])
    members.set_active([0, 2])
    assert members.active == (0, 2)
    frozen = members.member_state_dict(1)
    for _ in range(5):
        metrics = step([0, 2])
    assert metrics.members == (0, 2) and metrics.critic_loss.shape == (2,)
    assert _max_difference(members.member_state_dict(1), frozen) == 0.0  # weights, targets, moments, steps
    members.set_active([0, 1, 2])  # member 1 again, 5 Adam steps behind the others
    for _ in range(3):
        step([0, 1, 2])
    for k, single in enumerate(singles):
        assert _max_difference(members.member_state_dict(k), single.state_dict()) <= ATOL


def test_the_whole_state_dict_round_trips_and_continues_bit_for_bit() -> None:
    cfg = _config()
    a = Members(OBS, ACT, cfg, CPU, [0, 1, 2])
    gen = torch.Generator().manual_seed(5)
    for _ in range(3):
        a.update(stack_batches(_batches(gen, 3)))
    a.set_active([1, 2])
    a.update(stack_batches(_batches(gen, 2)))
    buffer = io.BytesIO()
    torch.save(a.state_dict(), buffer)
    buffer.seek(0)
    b = Members(OBS, ACT, cfg, CPU, [40, 41, 42])
    b.load_state_dict(torch.load(buffer, weights_only=True))
    assert b.active == (1, 2)
    assert _max_difference(a.state_dict(), b.state_dict()) == 0.0
    batch = stack_batches(_batches(gen, 2))
    ma, mb = a.update(batch), b.update(batch)
    assert torch.equal(ma.critic_loss, mb.critic_loss) and torch.equal(ma.actor_loss, mb.actor_loss)
    assert _max_difference(a.state_dict(), b.state_dict()) == 0.0
    with pytest.raises(ValueError, match="must hold 2 members, got 3"):
        Members(OBS, ACT, cfg, CPU, [0, 1]).load_state_dict(a.state_dict())


def test_a_member_loads_a_single_runs_checkpoint_and_refuses_a_foreign_one() -> None:
    cfg = _config()
    members = Members(OBS, ACT, cfg, CPU, [0, 1])
    single = DDPG(OBS, ACT, cfg, CPU, 77)
    for batch in _batches(torch.Generator().manual_seed(6), 2):
        single.update(batch)
    members.load_member_state_dict(1, single.state_dict())
    assert _max_difference(members.member_state_dict(1), single.state_dict()) == 0.0
    before = members.member_state_dict(0)
    wrong_lr = DDPG(OBS, ACT, _config(actor_lr=5e-4), CPU, 0).state_dict()
    with pytest.raises(ValueError, match="lr 0.0005"):
        members.load_member_state_dict(0, wrong_lr)
    with pytest.raises(ValueError, match="checkpoint dims"):
        members.load_member_state_dict(0, DDPG(OBS + 1, ACT, cfg, CPU, 0).state_dict())
    after = members.member_state_dict(0)
    assert _max_difference(after, before) == 0.0
    assert after["actor_optimizer"]["param_groups"][0]["lr"] == cfg.actor_lr  # the failed load left no trace
    with pytest.raises(ValueError, match=r"member must be an int in \[0, 2\)"):
        members.member_state_dict(2)


def test_act_is_each_members_policy() -> None:
    cfg = _config()
    members = Members(OBS, ACT, cfg, CPU, [0, 1, 2])
    singles = [DDPG(OBS, ACT, cfg, CPU, s) for s in (0, 1, 2)]
    obs = np.random.default_rng(0).standard_normal((3, 7, OBS)).astype(np.float32)
    actions = members.act(obs)
    assert actions.shape == (3, 7, ACT) and actions.dtype == np.float32
    for k, agent in enumerate(singles):
        np.testing.assert_allclose(actions[k], agent.act(obs[k]), rtol=0, atol=1e-6)
    assert members.act(obs[:, 0]).shape == (3, ACT)
    with pytest.raises(ValueError, match=r"obs must have shape \(3, B, 3\)"):
        members.act(obs[:2])


def test_update_checks_the_batch_against_the_active_members() -> None:
    members = Members(OBS, ACT, _config(), CPU, [0, 1, 2])
    members.set_active([2])
    with pytest.raises(ValueError, match=r"shape \(1, B, 3\) \(the active members \[2\]\)"):
        members.update(stack_batches(_batches(torch.Generator().manual_seed(7), 3)))
    members.set_active([])
    with pytest.raises(ValueError, match="no active member"):
        members.update(stack_batches(_batches(torch.Generator().manual_seed(7), 1)))
    with pytest.raises(ValueError, match="one kind"):
        stack_batches([*_batches(torch.Generator(), 1), *_batches(torch.Generator(), 1, n_step=True)])


@pytest.mark.parametrize(
    ("overrides", "named"),
    [
        ({"batch_norm": True}, "agent.batch_norm=true (batch statistics per member)"),
        ({"extras": ResearchExtras(smooth_spatial=0.05)}, "agent.extras.smooth_spatial > 0 (CAPS's spatial term)"),
        ({"precision": "bfloat16"}, "agent.precision=bfloat16"),
        ({"extras": ResearchExtras(symmetric_actor=True)}, "agent.extras.symmetric_actor=true"),
        ({"extras": ResearchExtras(target_noise=0.2)}, "agent.extras.target_noise > 0 (TD3 target smoothing)"),
        ({"extras": ResearchExtras(action_l2=0.1)}, "agent.extras.action_l2 > 0"),
        ({"extras": ResearchExtras(preactivation_l2=0.1)}, "agent.extras.preactivation_l2 > 0"),
    ],
)
def test_unsupported_options_are_refused_in_one_line(overrides: dict[str, Any], named: str) -> None:
    cfg = _config(**overrides)
    assert unsupported_options(cfg) == [named]
    with pytest.raises(ConfigError) as err:
        Members(OBS, ACT, cfg, CPU, [0, 1])
    message = str(err.value)
    assert "\n" not in message and named in message and "one process each" in message


def test_the_defaults_are_supported() -> None:
    assert unsupported_options(AgentConfig()) == []


def test_the_benchmark_command_runs_and_writes_its_json(tmp_path: Any, capsys: pytest.CaptureFixture[str]) -> None:
    from ddpg_uav.bench import members as bench

    out = tmp_path / "members.json"
    args = ["--sizes", "8", "--members", "1", "2", "--repeats", "1", "--block-s", "0.001", "--vmap", "2"]
    results = bench.main([*args, "--json", str(out)])
    assert "2 members (by hand)" in capsys.readouterr().out
    assert [r["way"] for r in results["updates"][0]["rows"]][:3] == [
        "single (fast default)",
        "single (autograd)",
        "1 members (by hand)",
    ]
    ways = results["gradients"][0]["ways"]
    assert all(w["max_abs_gradient_difference_to_by_hand"] < 1e-5 for w in ways.values())
    assert out.exists()


def test_one_member_by_hand_is_the_single_agent_bit_for_bit_with_torchs_kernels() -> None:
    """N = 1 on the hand-derived path with torch's own kernels (``agent.onednn_min_width`` leaves [64, 64] to them):
    a one-member batched product rounds as the plain one does on this CPU, so the weights are equal bit for bit (for
    N > 1 only to float32 rounding: the tests above)."""
    cfg = _config()
    members, single = Members(OBS, ACT, cfg, CPU, [3]), DDPG(OBS, ACT, cfg, CPU, 3)
    for batch in _batches(torch.Generator().manual_seed(8), 20):
        members.update(stack_batches([batch]))
        single.update(batch)
    assert _max_difference(members.member_state_dict(0), single.state_dict()) == 0.0
