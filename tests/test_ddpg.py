"""DDPG formulas (eqs. 18, 21, 23) against hand values, and the DDPG agent's update, acting and checkpoints."""

from __future__ import annotations

import copy
import io
import math

import numpy as np
import pytest
import torch
from torch import nn

from ddpg_uav.agent.buffer import NStepReplayBatch, ReplayBatch
from ddpg_uav.agent.ddpg import (
    DDPG,
    ActionInput,
    Activation,
    AgentConfig,
    AutogradUpdate,
    ResearchExtras,
    UpdateMetrics,
    actor_loss,
    critic_loss,
    soft_update_,
    td_target,
)
from ddpg_uav.agent.extras import smoothed_target_action
from ddpg_uav.agent.fast.manual_update import ManualUpdate
from ddpg_uav.agent.networks import Actor, Critic

CPU = torch.device("cpu")


def _set(layer: nn.Linear, weight: list[list[float]], bias: list[float]) -> None:
    with torch.no_grad():
        layer.weight.copy_(torch.tensor(weight))
        layer.bias.copy_(torch.tensor(bias))


def _tiny_nets() -> tuple[Actor, Critic]:
    """obs 1, action 1, one hidden unit, ReLU; weights chosen so the values below are exact by hand.

    actor:  mu(s) = tanh(0 * relu(s) + atanh(0.5)) = 0.5 for every s
    critic: Q(s, a) = 3 relu(2 s + a) + 0.5
    """
    actor = Actor(1, 1, [1])
    _set(actor.hidden[0], [[1.0]], [0.0])
    _set(actor.out, [[0.0]], [math.atanh(0.5)])
    critic = Critic(1, 1, [1], action_input=ActionInput.FIRST)
    _set(critic.hidden[0], [[2.0, 1.0]], [0.0])
    _set(critic.out, [[3.0]], [0.5])
    return actor, critic


def _hand_batch() -> ReplayBatch:
    # rows: bootstrap; terminated (no bootstrap); truncated (stored as terminated = 0: bootstraps); relu dead zone.
    return ReplayBatch(
        observations=torch.zeros(4, 1),
        actions=torch.ones(4, 1),
        rewards=torch.tensor([1.0, 1.0, -1.0, 0.0]),
        next_observations=torch.tensor([[1.0], [1.0], [0.5], [-1.0]]),
        terminations=torch.tensor([0.0, 1.0, 0.0, 0.0]),
    )


def test_td_target_eq18_hand_values_terminated_rows_do_not_bootstrap() -> None:
    actor, critic = _tiny_nets()
    b = _hand_batch()
    y = td_target(b.rewards, b.terminations, b.next_observations, actor, critic, gamma=0.9)
    # Q'(1, .5) = 3 * 2.5 + .5 = 8;  Q'(.5, .5) = 3 * 1.5 + .5 = 5;  Q'(-1, .5) = 3 * 0 + .5 = .5
    expected = torch.tensor([1 + 0.9 * 8.0, 1.0, -1 + 0.9 * 5.0, 0 + 0.9 * 0.5])
    torch.testing.assert_close(y, expected, rtol=0, atol=1e-6)
    assert not y.requires_grad


def test_td_target_nstep_hand_values() -> None:
    """y = R + gamma^m (1 - d) Q'(s_{t+m}, mu'(s_{t+m})): each row's own discount, terminal rows none."""
    actor, critic = _tiny_nets()
    b = _hand_batch()
    discounts = torch.tensor([0.9**3, 0.9**2, 0.9, 0.9**3])
    y = td_target(b.rewards, b.terminations, b.next_observations, actor, critic, gamma=0.5, discounts=discounts)
    expected = torch.tensor([1 + 0.9**3 * 8.0, 1.0, -1 + 0.9 * 5.0, 0 + 0.9**3 * 0.5])  # gamma unused
    torch.testing.assert_close(y, expected, rtol=0, atol=1e-6)
    one_step = td_target(b.rewards, b.terminations, b.next_observations, actor, critic, gamma=0.9)
    torch.testing.assert_close(
        td_target(b.rewards, b.terminations, b.next_observations, actor, critic, 0.5, torch.full((4,), 0.9)),
        one_step,
        rtol=0,
        atol=1e-6,
    )


@pytest.mark.parametrize("gradients", ["manual", "autograd"])
def test_nstep_update_bootstraps_from_the_rows_bootstrap_state(gradients: str) -> None:
    """An n-step batch whose bootstrap state is s' and discount gamma is the one-step batch: the same update
    to rounding on both gradient paths; moving the bootstrap state moves the critic step."""
    cfg = AgentConfig(hidden_sizes=[8, 8], batch_size=16, buffer_size=100, gradients=gradients)
    gen = torch.Generator().manual_seed(0)
    obs, nxt = torch.randn(16, 3, generator=gen), torch.randn(16, 3, generator=gen)
    plain = ReplayBatch(
        obs,
        torch.rand(16, 1, generator=gen) * 2 - 1,
        torch.randn(16, generator=gen),
        nxt,
        (torch.rand(16, generator=gen) < 0.2).float(),
    )
    as_nstep = NStepReplayBatch(*plain, nxt.clone(), torch.full((16,), cfg.gamma))
    elsewhere = as_nstep._replace(bootstrap_observations=nxt + 1.0)
    agents = [DDPG(3, 1, cfg, CPU, seed=1) for _ in range(3)]
    losses = [agent.update(batch).critic_loss for agent, batch in zip(agents, (plain, as_nstep, elsewhere))]
    ref, same, _ = (a.critic.state_dict() for a in agents)
    for key in ref:
        torch.testing.assert_close(same[key], ref[key], rtol=0, atol=1e-6)
    torch.testing.assert_close(losses[1], losses[0])
    assert not torch.allclose(losses[2], losses[0])  # the target bootstrapped from the moved state


def test_critic_loss_eq18_hand_value() -> None:
    actor, critic = _tiny_nets()
    b = _hand_batch()
    y = td_target(b.rewards, b.terminations, b.next_observations, actor, critic, gamma=0.9)
    q = critic(b.observations, b.actions)  # Q(0, 1) = 3 * 1 + .5 = 3.5 on every row
    torch.testing.assert_close(q, torch.full((4,), 3.5))
    # errors 4.7, -2.5, 0, -3.05 -> mean of squares (22.09 + 6.25 + 0 + 9.3025) / 4
    torch.testing.assert_close(critic_loss(q, y), torch.tensor(37.6425 / 4), rtol=0, atol=1e-5)


def test_actor_loss_eq21_gradient_is_explicit_chain_rule() -> None:
    gen = torch.Generator().manual_seed(3)
    obs_dim, act_dim, batch = 3, 2, 7
    actor = Actor(obs_dim, act_dim, [5, 4], Activation.TANH, final_layer_init=0.5, generator=gen)
    critic = Critic(obs_dim, act_dim, [6, 5], Activation.TANH, final_layer_init=0.5, generator=gen)
    s = torch.randn(batch, obs_dim, generator=gen)
    params = dict(actor.named_parameters())

    loss = actor_loss(s, actor, critic)
    grads = torch.autograd.grad(loss, list(params.values()))

    # Explicit eq. (21): grad_theta J = E_s[ grad_a Q(s, a)|a=mu(s) . grad_theta mu(s) ], loss = -J.
    a = actor(s).detach().requires_grad_(True)
    dq_da = torch.autograd.grad(critic(s, a).sum(), a)[0]  # (B, A): row b is grad_a Q(s_b, a_b)
    jac = torch.func.jacrev(lambda p: torch.func.functional_call(actor, p, (s,)))(
        {k: v.detach() for k, v in params.items()}
    )  # name -> (B, A, *param shape): d mu_a(s_b) / d theta
    for g, (name, j) in zip(grads, jac.items()):
        expected = -torch.einsum("ba,ba...->...", dq_da, j) / batch
        torch.testing.assert_close(g, expected, rtol=1e-5, atol=1e-7, msg=name)


def test_soft_update_eq23_exact_at_tau_03_and_copy_at_tau_1() -> None:
    gen = torch.Generator().manual_seed(0)
    src = Critic(3, 1, [4, 4], generator=gen)
    dst = Critic(3, 1, [4, 4], generator=gen)
    before = [p.detach().clone() for p in dst.parameters()]
    soft_update_(dst, src, 0.3)
    for p_new, p_old, p_src in zip(dst.parameters(), before, src.parameters()):
        expected = 0.3 * p_src.double() + 0.7 * p_old.double()
        torch.testing.assert_close(p_new.double(), expected, rtol=0, atol=1e-7)
    soft_update_(dst, src, 1.0)
    for p_new, p_src in zip(dst.parameters(), src.parameters()):
        assert torch.equal(p_new, p_src)


def test_soft_update_eq23_moves_batch_norm_statistics() -> None:
    gen = torch.Generator().manual_seed(0)
    src = Actor(3, 1, [4, 4], batch_norm=True, generator=gen)
    dst = copy.deepcopy(src)
    src.train()
    src(torch.randn(16, 3, generator=gen) * 5 + 2)  # moves src's running stats
    stats = [(n, b) for n, b in src.named_buffers() if b.is_floating_point()]
    assert stats, "batch norm should register running statistics"
    old = {n: b.clone() for n, b in dst.named_buffers()}
    soft_update_(dst, src, 0.3)
    dst_buffers = dict(dst.named_buffers())
    for name, b_src in stats:
        torch.testing.assert_close(dst_buffers[name], 0.3 * b_src + 0.7 * old[name], rtol=0, atol=1e-6)
    for name, b_src in src.named_buffers():
        if not b_src.is_floating_point():  # num_batches_tracked is copied
            assert torch.equal(dst_buffers[name], b_src)


def test_soft_update_rejects_bad_tau() -> None:
    a, b = Actor(2, 1, [3]), Actor(2, 1, [3])
    with pytest.raises(ValueError, match="tau must be in"):
        soft_update_(a, b, 1.5)


def random_batch(gen: torch.Generator, n: int = 32, obs_dim: int = 3, act_dim: int = 1) -> ReplayBatch:
    """A minibatch of random transitions, a fifth of them terminal (tests/test_adam.py uses it too)."""
    return ReplayBatch(
        torch.randn(n, obs_dim, generator=gen),
        torch.rand(n, act_dim, generator=gen) * 2 - 1,
        torch.randn(n, generator=gen),
        torch.randn(n, obs_dim, generator=gen),
        (torch.rand(n, generator=gen) < 0.2).float(),
    )


def _reference_update(ref: dict, batch: ReplayBatch, cfg: AgentConfig) -> None:
    """Textbook DDPG step with torch.optim.Adam.step, zero_grad/backward, requires_grad toggling, eq. (23)."""
    obs, act, rew, nxt, term = batch
    with torch.no_grad():
        y = rew + cfg.gamma * (1 - term) * ref["critic_t"](nxt, ref["actor_t"](nxt))
    loss = ((ref["critic"](obs, act) - y) ** 2).mean()
    ref["opt_c"].zero_grad()
    loss.backward()
    if cfg.max_grad_norm is not None:
        nn.utils.clip_grad_norm_(ref["critic"].parameters(), cfg.max_grad_norm)
    ref["opt_c"].step()
    ref["critic"].requires_grad_(False)
    a_loss = -ref["critic"](obs, ref["actor"](obs)).mean()
    ref["opt_a"].zero_grad()
    a_loss.backward()
    if cfg.max_grad_norm is not None:
        nn.utils.clip_grad_norm_(ref["actor"].parameters(), cfg.max_grad_norm)
    ref["opt_a"].step()
    ref["critic"].requires_grad_(True)
    with torch.no_grad():
        for t, s in ((ref["actor_t"], ref["actor"]), (ref["critic_t"], ref["critic"])):
            for pt, ps in zip(t.parameters(), s.parameters()):
                pt.copy_(cfg.tau * ps + (1 - cfg.tau) * pt)


def _reference_from(agent: DDPG, cfg: AgentConfig, fused: bool) -> dict:
    ref = {
        "actor": copy.deepcopy(agent.actor),
        "critic": copy.deepcopy(agent.critic),
        "actor_t": copy.deepcopy(agent.actor_target),
        "critic_t": copy.deepcopy(agent.critic_target),
    }
    ref["opt_a"] = torch.optim.Adam(ref["actor"].parameters(), lr=cfg.actor_lr, fused=fused)
    ref["opt_c"] = torch.optim.Adam(
        ref["critic"].parameters(), lr=cfg.critic_lr, weight_decay=cfg.weight_decay, fused=fused
    )
    return ref


@pytest.mark.parametrize(
    "cfg",
    [
        AgentConfig(hidden_sizes=[8, 8], tau=0.3, actor_lr=1e-2, critic_lr=1e-2),
        AgentConfig(
            hidden_sizes=[8, 6],
            tau=0.1,
            actor_lr=1e-2,
            critic_lr=1e-2,
            weight_decay=0.01,
            max_grad_norm=0.05,
            action_input=ActionInput.SECOND,
            activation=Activation.TANH,
        ),
    ],
    ids=["plain", "clip-decay-second"],
)
def test_update_matches_textbook_ddpg_and_actor_step_leaves_critic_alone(cfg: AgentConfig) -> None:
    agent = DDPG(3, 1, cfg, CPU, seed=0)
    ref = _reference_from(agent, cfg, fused=True)
    gen = torch.Generator().manual_seed(1)
    batches = [random_batch(gen) for _ in range(4)]
    agent.update(batches[0])
    _reference_update(ref, batches[0], cfg)
    # One step: identical kernels, so the online networks agree bit for bit. The critic equals a critic that
    # only took its own Adam step on eq. (18): the actor step did not touch its weights.
    for mine, theirs in ((agent.actor, ref["actor"]), (agent.critic, ref["critic"])):
        for p, q in zip(mine.parameters(), theirs.parameters()):
            assert torch.equal(p, q)
    for b in batches[1:]:
        agent.update(b)
        _reference_update(ref, b, cfg)
    for mine, key in (
        (agent.actor, "actor"),
        (agent.critic, "critic"),
        (agent.actor_target, "actor_t"),
        (agent.critic_target, "critic_t"),
    ):
        for p, q in zip(mine.parameters(), ref[key].parameters()):
            torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)
    # The optimizers' own state is what advanced (checkpoint format = torch.optim.Adam's).
    assert int(agent.critic_optimizer.state[agent.critic.out.weight]["step"]) == len(batches)


def test_update_returns_0d_detached_tensors() -> None:
    agent = DDPG(3, 1, AgentConfig(hidden_sizes=[8, 8]), CPU, seed=0)
    m = agent.update(random_batch(torch.Generator().manual_seed(0)))
    assert isinstance(m, UpdateMetrics)
    for t in m:
        assert isinstance(t, torch.Tensor) and t.ndim == 0 and not t.requires_grad


def test_targets_start_as_copies_in_eval_mode_without_grad() -> None:
    agent = DDPG(3, 1, AgentConfig(hidden_sizes=[8, 8], batch_norm=True), CPU, seed=0)
    for net, tgt in ((agent.actor, agent.actor_target), (agent.critic, agent.critic_target)):
        assert not tgt.training
        assert all(not p.requires_grad for p in tgt.parameters())
        for (n1, a), (n2, b) in zip(net.state_dict().items(), tgt.state_dict().items()):
            assert n1 == n2 and torch.equal(a, b)
    agent.update(random_batch(torch.Generator().manual_seed(0)))
    assert not agent.actor_target.training and not agent.critic_target.training


def test_update_with_batch_norm_moves_target_statistics_by_tau() -> None:
    cfg = AgentConfig(hidden_sizes=[8, 8], batch_norm=True, tau=0.3)
    agent = DDPG(3, 1, cfg, CPU, seed=0)
    old = {n: b.clone() for n, b in agent.critic_target.named_buffers()}
    agent.update(random_batch(torch.Generator().manual_seed(0)))
    online = dict(agent.critic.named_buffers())
    moved = 0
    for name, b in agent.critic_target.named_buffers():
        if b.is_floating_point():
            torch.testing.assert_close(b, 0.3 * online[name] + 0.7 * old[name], rtol=0, atol=1e-6)
            moved += int(not torch.equal(b, old[name]))
    assert moved > 0


def test_act_eq25_is_eval_mode_no_grad_and_restores_mode() -> None:
    agent = DDPG(3, 2, AgentConfig(hidden_sizes=[8, 8], batch_norm=True), CPU, seed=0)
    agent.update(ReplayBatch(*random_batch(torch.Generator().manual_seed(0), act_dim=2)))  # non-trivial BN stats
    obs = np.random.default_rng(0).standard_normal((5, 3)).astype(np.float32)
    agent.actor.train()
    a = agent.act(obs)
    assert agent.actor.training  # restored
    assert a.shape == (5, 2) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)
    agent.actor.eval()
    with torch.no_grad():
        expected = agent.actor(torch.from_numpy(obs)).numpy()
    np.testing.assert_array_equal(a, expected)  # eval mode: running statistics, batch-independent
    # a single observation: the same action up to rounding (a 1-row product may take another BLAS kernel than a
    # 5-row one: at 1 thread on an AVX2 CPU the last bit differs)
    np.testing.assert_allclose(agent.act(obs[0]), expected[0], rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match="obs must have shape"):
        agent.act(np.zeros((2, 4)))


def test_seeded_runs_are_bit_for_bit_repeatable() -> None:
    cfg = AgentConfig(hidden_sizes=[16, 16])
    agents = [DDPG(3, 1, cfg, CPU, seed=7) for _ in range(2)]
    other = DDPG(3, 1, cfg, CPU, seed=8)
    assert not torch.equal(agents[0].actor.out.weight, other.actor.out.weight)
    for agent in agents:
        gen = torch.Generator().manual_seed(5)
        for _ in range(10):
            agent.update(random_batch(gen))
    for a, b in zip(agents[0].state_dict()["critic"].values(), agents[1].state_dict()["critic"].values()):
        assert torch.equal(a, b)
    for a, b in zip(agents[0].actor_target.parameters(), agents[1].actor_target.parameters()):
        assert torch.equal(a, b)


def test_seeding_does_not_touch_global_rng() -> None:
    state = torch.random.get_rng_state()
    DDPG(3, 1, AgentConfig(hidden_sizes=[8, 8]), CPU, seed=0)
    assert torch.equal(state, torch.random.get_rng_state())


def test_state_dict_roundtrip_weights_only_and_continues_identically() -> None:
    cfg = AgentConfig(hidden_sizes=[8, 8], batch_norm=True)
    agent = DDPG(3, 1, cfg, CPU, seed=0)
    gen = torch.Generator().manual_seed(0)
    for _ in range(3):
        agent.update(random_batch(gen))
    f = io.BytesIO()
    torch.save(agent.state_dict(), f)
    f.seek(0)
    state = torch.load(f, weights_only=True)
    clone = DDPG(3, 1, cfg, CPU, seed=123)
    clone.load_state_dict(state)
    b = random_batch(gen)
    agent.update(b)
    clone.update(b)
    for key in ("actor", "critic", "actor_target", "critic_target"):
        for x, y in zip(agent.state_dict()[key].values(), clone.state_dict()[key].values()):
            assert torch.equal(x, y)
    with pytest.raises(ValueError, match="checkpoint dims"):
        DDPG(4, 1, cfg, CPU, seed=0).load_state_dict(state)


@pytest.mark.parametrize("activation", ["relu", "tanh", "elu"])
def test_act_without_batch_norm_keeps_mode_and_equals_forward(activation: str) -> None:
    # relu / tanh: act() runs the hand-written forward; it must equal Actor.forward bit for bit. elu: the module.
    agent = DDPG(3, 1, AgentConfig(hidden_sizes=[8, 8], activation=activation), CPU, seed=0)
    assert agent._manual_forward is (activation != "elu")
    obs = np.random.default_rng(0).standard_normal((4, 3)).astype(np.float32)
    for training in (True, False):
        agent.actor.train(training)
        a = agent.act(obs)
        assert agent.actor.training is training
        with torch.no_grad():
            np.testing.assert_array_equal(a, agent.actor(torch.from_numpy(obs)).numpy())


def _assert_the_pull_moves_only_the_actor_step(plain: DDPG, pulled: DDPG) -> None:
    """One update of each from the same batch: the critic step is eq. (18) alone and the logged actor loss stays
    eq. (21)'s, while the pulled actor's step differs."""
    batch = random_batch(torch.Generator().manual_seed(0))
    plain_metrics, pulled_metrics = plain.update(batch), pulled.update(batch)
    for a, b in zip(plain.critic.parameters(), pulled.critic.parameters()):
        assert torch.equal(a, b)
    assert any(not torch.equal(a, b) for a, b in zip(plain.actor.parameters(), pulled.actor.parameters()))
    assert torch.equal(plain_metrics.actor_loss, pulled_metrics.actor_loss)


def test_preactivation_penalty_changes_only_the_actor_step_and_takes_autograd() -> None:
    plain = DDPG(3, 1, AgentConfig(hidden_sizes=[8, 8], gradients="autograd"), CPU, seed=0)
    config = AgentConfig(hidden_sizes=[8, 8], extras=ResearchExtras(preactivation_l2=1.0))
    assert not config.uses_manual_gradients()  # under gradients=auto
    _assert_the_pull_moves_only_the_actor_step(plain, DDPG(3, 1, config, CPU, seed=0))
    with pytest.raises(ValueError, match="agent.extras.preactivation_l2 must be >= 0, got -0.1"):
        ResearchExtras(preactivation_l2=-0.1)
    with pytest.raises(ValueError, match="agent.extras.preactivation_bound must be >= 0, got -1.0"):
        ResearchExtras(preactivation_l2=0.1, preactivation_bound=-1.0)
    with pytest.raises(
        ValueError, match=r"agent.extras.preactivation_bound must be 0 unless agent.extras.preactivation_l2 > 0"
    ):
        ResearchExtras(preactivation_bound=3.0)
    with pytest.raises(ValueError, match="'auto' or 'autograd' with agent.extras.preactivation_l2 > 0"):
        AgentConfig(extras=ResearchExtras(preactivation_l2=0.1), gradients="manual")


@pytest.mark.parametrize("gradients", ["manual", "autograd"])
def test_action_penalty_changes_only_the_actor_step(gradients: str) -> None:
    plain = DDPG(3, 1, AgentConfig(hidden_sizes=[8, 8], gradients=gradients), CPU, seed=0)
    pulled = DDPG(
        3, 1, AgentConfig(hidden_sizes=[8, 8], gradients=gradients, extras=ResearchExtras(action_l2=1.0)), CPU, seed=0
    )
    _assert_the_pull_moves_only_the_actor_step(plain, pulled)
    with pytest.raises(ValueError, match="agent.extras.action_l2 must be >= 0, got -0.1"):
        ResearchExtras(action_l2=-0.1)


def test_smoothing_takes_autograd_under_auto_and_the_hand_derived_path_only_when_asked() -> None:
    caps = ResearchExtras(smooth_temporal=0.1)
    assert not AgentConfig(extras=caps).uses_manual_gradients()  # the published CAPS runs' path
    assert AgentConfig().uses_manual_gradients()
    assert AgentConfig(extras=ResearchExtras(smooth_spatial=0.1), gradients="manual").uses_manual_gradients()
    with pytest.raises(ValueError, match="agent.gradients must be 'auto' or 'autograd' with batch_norm=true"):
        AgentConfig(extras=ResearchExtras(smooth_spatial=0.1), gradients="manual", batch_norm=True)
    with pytest.raises(ValueError, match="agent.extras.smooth_sigma must be > 0"):
        ResearchExtras(smooth_sigma=0.0)


def test_smoothing_changes_only_the_actor_step_and_resumes_exactly() -> None:
    cfg = AgentConfig(hidden_sizes=[8, 8], extras=ResearchExtras(smooth_temporal=0.5, smooth_spatial=0.5))
    plain, smooth = DDPG(3, 1, AgentConfig(hidden_sizes=[8, 8]), CPU, seed=0), DDPG(3, 1, cfg, CPU, seed=0)
    batch = random_batch(torch.Generator().manual_seed(0))
    plain.update(batch)
    smooth.update(batch)
    for a, b in zip(plain.critic.parameters(), smooth.critic.parameters()):  # the critic step is eq. (18) alone
        torch.testing.assert_close(a, b)
    assert any(not torch.equal(a, b) for a, b in zip(plain.actor.parameters(), smooth.actor.parameters()))
    # a copy restored from state_dict (networks, optimizers and the perturbation generator) continues identically
    copy_ = DDPG(3, 1, cfg, CPU, seed=1)
    copy_.load_state_dict(copy.deepcopy(smooth.state_dict()))  # a copy: Adam's load_state_dict keeps tensors as given
    second = random_batch(torch.Generator().manual_seed(1))
    smooth.update(second)
    copy_.update(second)
    for a, b in zip(smooth.actor.parameters(), copy_.actor.parameters()):
        assert torch.equal(a, b)


@pytest.mark.parametrize("gradients", ["autograd", "manual"])
def test_target_noise_changes_only_the_td_target_and_resumes_exactly(gradients: str) -> None:
    plain_cfg = AgentConfig(hidden_sizes=[8, 8], gradients=gradients)
    cfg = AgentConfig(hidden_sizes=[8, 8], gradients=gradients, extras=ResearchExtras(target_noise=0.2))
    plain, noisy = DDPG(3, 1, plain_cfg, CPU, seed=0), DDPG(3, 1, cfg, CPU, seed=0)
    for a, b in zip(plain.actor.parameters(), noisy.actor.parameters()):  # the same networks to start with
        assert torch.equal(a, b)
    batch = random_batch(torch.Generator().manual_seed(0))
    # the critic's first step by hand: eq. (18) towards Q'(s', clip(mu'(s') + clip(eps), -1, 1)), eps from the
    # agent's own generator (seeded from the network seed + 2)
    gen = torch.Generator().manual_seed(torch.Generator().manual_seed(0).initial_seed() + 2)
    with torch.no_grad():
        a_next = smoothed_target_action(noisy.actor_target(batch.next_observations), 0.2, 0.5, gen)
        y = td_target(
            batch.rewards, batch.terminations, batch.next_observations, lambda s: a_next, noisy.critic_target, 0.99
        )
    q = noisy.critic(batch.observations, batch.actions)
    expected_loss = critic_loss(q, y)
    plain_metrics, noisy_metrics = plain.update(batch), noisy.update(batch)
    torch.testing.assert_close(noisy_metrics.critic_loss, expected_loss.detach())
    assert not torch.equal(plain_metrics.critic_loss, noisy_metrics.critic_loss)
    assert any(not torch.equal(a, b) for a, b in zip(plain.critic.parameters(), noisy.critic.parameters()))
    # a copy restored from state_dict (networks, optimizers and the noise generator) continues identically
    copy_ = DDPG(3, 1, cfg, CPU, seed=1)
    copy_.load_state_dict(copy.deepcopy(noisy.state_dict()))
    second = random_batch(torch.Generator().manual_seed(1))
    noisy.update(second)
    copy_.update(second)
    for a, b in zip(noisy.critic.parameters(), copy_.critic.parameters()):
        assert torch.equal(a, b)
    with pytest.raises(ValueError, match="no target_noise_generator state"):
        DDPG(3, 1, cfg, CPU, seed=0).load_state_dict(plain.state_dict())


def test_target_noise_off_draws_nothing_and_validates() -> None:
    assert AgentConfig().extras.target_noise == 0.0 and AgentConfig().extras.target_noise_clip == 0.5
    assert "target_noise_generator" not in DDPG(3, 1, AgentConfig(hidden_sizes=[8]), CPU, seed=0).state_dict()
    with pytest.raises(ValueError, match="agent.extras.target_noise must be >= 0, got -0.1"):
        ResearchExtras(target_noise=-0.1)
    with pytest.raises(ValueError, match="agent.extras.target_noise_clip must be > 0, got 0"):
        ResearchExtras(target_noise_clip=0)


def test_a_symmetric_actor_trains_through_autograd_and_stays_symmetric() -> None:
    mirror = ([1.0, -1.0, 1.0], [-1.0])  # eq. (6): distance, bearing, |N_a|
    cfg = AgentConfig(hidden_sizes=[16, 16], batch_size=32, extras=ResearchExtras(symmetric_actor=True))
    assert not cfg.uses_manual_gradients()
    agent = DDPG(3, 1, cfg, "cpu", seed=0, mirror=mirror)
    gen = torch.Generator().manual_seed(1)
    before = copy.deepcopy(agent.actor.state_dict())
    for _ in range(5):
        agent.update(random_batch(gen))
    assert any(not torch.equal(before[k], v) for k, v in agent.actor.state_dict().items())
    signs = torch.tensor(mirror[0])
    s = torch.randn(256, 3, generator=gen)
    for net in (agent.actor, agent.actor_target):
        with torch.no_grad():
            torch.testing.assert_close(net(s * signs), -net(s), atol=1e-7, rtol=0)
        assert net.mirror() == mirror
    with pytest.raises(ValueError, match=r"'auto' or 'autograd' with agent.extras.symmetric_actor=true"):
        AgentConfig(extras=ResearchExtras(symmetric_actor=True), gradients="manual")
    with pytest.raises(ValueError, match="agent.extras.symmetric_actor=true needs the task's left-right mirror signs"):
        DDPG(3, 1, cfg, "cpu", seed=0)


@pytest.mark.parametrize(
    "kw,manual",
    [
        ({}, True),
        ({"gradients": "autograd"}, False),
        ({"extras": ResearchExtras(smooth_temporal=0.1)}, False),  # auto leaves CAPS to autograd
        ({"extras": ResearchExtras(smooth_temporal=0.1), "gradients": "manual"}, True),
        ({"batch_norm": True}, False),
        ({"activation": "elu"}, False),
    ],
)
def test_the_update_hands_off_to_the_strategy_the_config_names(kw: dict, manual: bool) -> None:
    """One update, two strategies: the hand-derived one wherever AgentConfig.uses_manual_gradients says so, autograd
    everywhere else; both satisfy UpdateStrategy and step every network."""
    cfg = AgentConfig(hidden_sizes=[8, 8], **kw)
    agent = DDPG(3, 1, cfg, CPU, seed=0)
    assert cfg.uses_manual_gradients() is manual
    assert isinstance(agent.strategy, ManualUpdate if manual else AutogradUpdate)
    before = copy.deepcopy(agent.state_dict())
    agent.update(random_batch(torch.Generator().manual_seed(0)))
    for key in ("actor", "critic", "actor_target", "critic_target"):
        assert any(not torch.equal(before[key][k], v) for k, v in getattr(agent, key).state_dict().items()), key
