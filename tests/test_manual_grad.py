"""The hand-derived passes of ``ddpg_uav.agent.fast.manual_grad`` against autograd, and DDPG's use of them."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from ddpg_uav.agent.buffer import ReplayBuffer
from ddpg_uav.agent.ddpg import DDPG, AgentConfig, GradientMode, ResearchExtras
from ddpg_uav.agent.fast import manual_grad
from ddpg_uav.agent.fast.manual_update import ManualUpdate
from ddpg_uav.agent.networks import Actor, Critic
from ddpg_uav.errors import SlowPrecisionWarning

OBS, ACT, B = 3, 2, 32
NETS = [(act, ai, hs) for act in ("relu", "tanh") for ai in ("first", "second") for hs in ([8], [16, 16], [8, 8, 8])]


def _manual(agent: DDPG) -> bool:
    """Whether the agent's update takes the hand-derived strategy."""
    return isinstance(agent.strategy, ManualUpdate)


def _nets(activation: str, action_input: str, hidden: list[int]) -> tuple[Actor, Critic]:
    gen = torch.Generator().manual_seed(1)
    # a large last-layer init, so that tanh and the last layer's gradients are far from trivial
    return (
        Actor(OBS, ACT, hidden, activation, False, 0.5, gen),
        Critic(OBS, ACT, hidden, activation, False, 0.5, action_input, gen),
    )


def _batch() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(2)
    obs = torch.randn(B, OBS, generator=gen)
    action = torch.rand(B, ACT, generator=gen) * 2 - 1
    upstream = torch.randn(B, generator=gen)
    return obs, action, upstream


@pytest.mark.parametrize("activation,action_input,hidden", NETS)
def test_critic_forward_and_weight_gradients_match_autograd(activation, action_input, hidden) -> None:
    _, critic = _nets(activation, action_input, hidden)
    obs, action, grad_q = _batch()
    q = critic(obs, action)
    expected = torch.autograd.grad(q, list(critic.parameters()), grad_q)
    with torch.no_grad():
        fwd = manual_grad.critic_forward(critic, obs, action)
        got = manual_grad.critic_backward(critic, fwd, grad_q)
    torch.testing.assert_close(fwd.q, q)
    assert len(got) == len(expected)
    for g, e in zip(got, expected):
        assert g.shape == e.shape
        torch.testing.assert_close(g, e)


@pytest.mark.parametrize("activation,action_input,hidden", NETS)
def test_critic_action_gradient_matches_autograd(activation, action_input, hidden) -> None:
    _, critic = _nets(activation, action_input, hidden)
    obs, action, grad_q = _batch()
    a = action.clone().requires_grad_(True)
    (expected,) = torch.autograd.grad(critic(obs, a), a, grad_q)
    with torch.no_grad():
        got = manual_grad.critic_action_grad(critic, manual_grad.critic_forward(critic, obs, action), grad_q)
    torch.testing.assert_close(got, expected)


@pytest.mark.parametrize("activation,action_input,hidden", NETS)
def test_actor_forward_and_gradients_match_autograd(activation, action_input, hidden) -> None:
    actor, _ = _nets(activation, action_input, hidden)
    obs, _, _ = _batch()
    mu = actor(obs)
    upstream = torch.randn(mu.shape, generator=torch.Generator().manual_seed(3))
    expected = torch.autograd.grad(mu, list(actor.parameters()), upstream)
    with torch.no_grad():
        fwd = manual_grad.actor_forward(actor, obs)
        got = manual_grad.actor_backward(actor, fwd, upstream)
    torch.testing.assert_close(fwd.action, mu)
    for g, e in zip(got, expected):
        assert g.shape == e.shape
        torch.testing.assert_close(g, e)


def _buffer() -> ReplayBuffer:
    rng = np.random.default_rng(0)
    n = 2000
    obs = rng.uniform(-1, 1, (n, OBS)).astype(np.float32)
    act = rng.uniform(-1, 1, (n, ACT)).astype(np.float32)
    rew = rng.standard_normal(n).astype(np.float32)
    term = rng.random(n) < 0.1
    buf = ReplayBuffer(n, OBS, ACT, torch.device("cpu"), seed=0)
    buf.add(obs, act, rew, np.roll(obs, 1, axis=0), term)
    return buf


def _trained(mode: str, **kw) -> tuple[DDPG, list]:
    agent = DDPG(OBS, ACT, AgentConfig(hidden_sizes=[16, 16], gradients=mode, **kw), "cpu", seed=0)
    metrics = [agent.update(b) for b in _buffer().sample_many(20, 64)]
    return agent, metrics


@pytest.mark.parametrize("activation,action_input,hidden", NETS)
@pytest.mark.parametrize("temporal,spatial", [(0.3, 0.0), (0.0, 0.7), (0.3, 0.7)])
def test_caps_gradients_match_autograd(activation, action_input, hidden, temporal, spatial) -> None:
    """eq. (21)'s actor gradient plus the CAPS terms (extras.smoothness_penalty), by hand and by autograd, from the
    same perturbation draws; one state pair whose actions coincide exercises the norm's subgradient at 0."""
    from ddpg_uav.agent.ddpg import actor_loss
    from ddpg_uav.agent.extras import smoothness_penalty

    actor, critic = _nets(activation, action_input, hidden)
    obs, _, _ = _batch()
    nxt = obs + 0.3 * torch.randn(obs.shape, generator=torch.Generator().manual_seed(4))
    nxt[0] = obs[0]
    params = list(actor.parameters())
    penalty = smoothness_penalty(obs, nxt, actor, temporal, spatial, 0.1, torch.Generator().manual_seed(9))
    expected = torch.autograd.grad(actor_loss(obs, actor, critic) + penalty, params)
    gen = torch.Generator().manual_seed(9)
    with torch.no_grad():
        pi = manual_grad.actor_forward(actor, obs)
        q_pi = manual_grad.critic_forward(critic, obs, pi.action)
        grad_action = manual_grad.critic_action_grad(critic, q_pi, q_pi.q.new_full((B,), -1.0 / B))
        grad_mu, others = manual_grad.smoothness_action_grads(actor, pi, nxt, temporal, spatial, 0.1, gen)
        got = manual_grad.actor_backward(actor, pi, grad_action + grad_mu)
        for fwd, grad in others:
            got = [g + h for g, h in zip(got, manual_grad.actor_backward(actor, fwd, grad))]
    assert len(others) == (temporal > 0) + (spatial > 0)
    for g, e in zip(got, expected):
        torch.testing.assert_close(g, e, rtol=1e-5, atol=1e-7)
    if spatial == 0:  # mu(s_0) = mu(s'_0): the norm's subgradient there is 0
        assert torch.equal(grad_mu[0], torch.zeros(ACT))


def test_manual_caps_updates_follow_the_autograd_ones_to_rounding() -> None:
    """Twenty updates with both CAPS terms under gradients=manual against gradients=autograd: the critic steps
    are the same, the actor steps agree to float32 rounding (autograd sums the parameter gradients of its
    separate actor passes in its own order), and the perturbation generator has drawn the same numbers."""
    kw = {"extras": ResearchExtras(smooth_temporal=0.5, smooth_spatial=0.3)}
    manual, m_metrics = _trained("manual", **kw)
    auto, a_metrics = _trained("autograd", **kw)
    assert _manual(manual) and not _manual(auto)
    assert not _manual(_trained("auto", **kw)[0])
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for p, q in zip(getattr(manual, name).parameters(), getattr(auto, name).parameters()):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-6, msg=name)
    for m, a in zip(m_metrics, a_metrics):
        for x, y in zip(m, a):
            torch.testing.assert_close(x, y, rtol=1e-4, atol=1e-6)
    assert torch.equal(manual._smooth_gen.get_state(), auto._smooth_gen.get_state())


@pytest.mark.parametrize(
    "kw",
    [{"extras": ResearchExtras(action_l2=0.3)}, {"extras": ResearchExtras(action_l2=0.3, smooth_temporal=0.5)}],
)
def test_manual_action_penalty_updates_follow_the_autograd_ones_to_rounding(kw) -> None:
    """Twenty updates with the action penalty (alone and beside a CAPS term) under gradients=manual against
    gradients=autograd: the same networks to float32 rounding (autograd sums the actor passes' parameter
    gradients in its own order; the hand-derived path adds 2 w mu / n at mu)."""
    manual, m_metrics = _trained("manual", **kw)
    auto, a_metrics = _trained("autograd", **kw)
    assert _manual(manual) and not _manual(auto)
    plain, _ = _trained("manual")
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for p, q in zip(getattr(manual, name).parameters(), getattr(auto, name).parameters()):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-6, msg=name)
    assert any(not torch.equal(p, q) for p, q in zip(manual.actor.parameters(), plain.actor.parameters()))
    for m, a in zip(m_metrics, a_metrics):
        for x, y in zip(m, a):
            torch.testing.assert_close(x, y, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize(
    "kw", [{}, {"action_input": "second", "activation": "tanh"}, {"max_grad_norm": 0.5, "weight_decay": 1e-2}]
)
def test_manual_update_equals_autograd_update(kw) -> None:
    """Twenty full updates (eqs. 18, 21, 23 with Adam) give the same networks, moments and metrics either way,
    bit for bit: the hand-derived passes call the kernels autograd calls, in the same order."""
    manual, m_metrics = _trained("manual", **kw)
    auto, a_metrics = _trained("autograd", **kw)
    assert _manual(manual) and not _manual(auto)
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for p, q in zip(getattr(manual, name).parameters(), getattr(auto, name).parameters()):
            assert torch.equal(p, q), name
    for m, a in zip(m_metrics, a_metrics):
        for x, y in zip(m, a):
            assert torch.equal(x, y)
    for opt in ("actor_optimizer", "critic_optimizer"):
        sm, sa = getattr(manual, opt).state_dict()["state"], getattr(auto, opt).state_dict()["state"]
        for k in sa:
            assert torch.equal(sm[k]["exp_avg_sq"], sa[k]["exp_avg_sq"])
            assert float(sm[k]["step"]) == float(sa[k]["step"]) == 20.0


def test_auto_takes_the_manual_path_only_where_it_applies() -> None:
    assert AgentConfig().uses_manual_gradients()
    assert AgentConfig(activation="tanh").uses_manual_gradients()
    assert not AgentConfig(batch_norm=True).uses_manual_gradients()
    assert not AgentConfig(activation="elu").uses_manual_gradients()
    assert not AgentConfig(gradients=GradientMode.AUTOGRAD).uses_manual_gradients()
    with pytest.raises(ValueError, match=r"^agent.gradients must be 'auto' or 'autograd' with batch_norm=true"):
        AgentConfig(gradients="manual", batch_norm=True)
    with pytest.raises(ValueError, match=r"^agent.gradients must be one of"):
        AgentConfig(gradients="numeric")


def test_batch_norm_under_auto_still_learns_through_autograd() -> None:
    agent, metrics = _trained("auto", batch_norm=True)
    assert not _manual(agent)
    assert all(torch.isfinite(v).all() for m in metrics for v in m)


def test_training_restores_the_callers_torch_settings(tmp_path, monkeypatch) -> None:
    """train() flushes subnormals and sets threads for its own run only (train.flush_denormal, torch_threads)."""
    from hydra import compose, initialize_config_dir

    from ddpg_uav.config import CONFIG_DIR, register_configs, validate
    from ddpg_uav.training.loop import flush_denormal_enabled, train

    register_configs()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = validate(
            compose(
                config_name="config",
                overrides=[
                    "tuned=none",
                    "task=attitude",
                    "train.total_steps=300",
                    "train.learning_starts=200",
                    "train.progress=false",
                    "agent.hidden_sizes=[8]",
                    "agent.buffer_size=1000",
                    "agent.batch_size=32",
                    "eval.episodes=2",
                    "eval.num_envs=2",
                    "train.eval_episodes=2",
                    "train.torch_threads=1",
                    "train.flush_denormal=true",
                    "eval.figures=false",
                ],
            )
        )
    threads = torch.get_num_threads()
    assert not flush_denormal_enabled()
    seen = {}
    import ddpg_uav.training.run as run_module

    original = run_module.make_agent

    def spy(*args, **kwargs):  # the agent is built inside the run: record the settings in force there
        seen.update(flush=flush_denormal_enabled(), threads=torch.get_num_threads())
        return original(*args, **kwargs)

    monkeypatch.setattr(run_module, "make_agent", spy)
    train(cfg, tmp_path)
    assert seen == {"flush": True, "threads": 1}
    assert not flush_denormal_enabled() and torch.get_num_threads() == threads


def _relative_error(got: torch.Tensor, expected: torch.Tensor) -> float:
    return float(
        torch.linalg.vector_norm(got.detach() - expected.detach()) / torch.linalg.vector_norm(expected.detach())
    )


@pytest.mark.parametrize("activation,action_input,hidden", NETS)
def test_bfloat16_passes_match_autograd_under_autocast(activation, action_input, hidden) -> None:
    """Under bfloat16 autocast (agent.precision=bfloat16) the hand-derived passes give what autograd gives under
    the same autocast, bit for bit (the same lowered products in the same order), with the parameter gradients
    in float32. Against the float32 gradients: bfloat16's 8 mantissa bits give relative errors of ~1e-2 (median
    < 0.02), and up to 0.18 where a ReLU input rounds across 0 in these tiny nets (max < 0.25)."""
    actor, critic = _nets(activation, action_input, hidden)
    obs, action, grad_q = _batch()
    upstream = torch.randn(B, ACT, generator=torch.Generator().manual_seed(3))
    exact_c = torch.autograd.grad(critic(obs, action), list(critic.parameters()), grad_q)
    exact_a = torch.autograd.grad(actor(obs), list(actor.parameters()), upstream)
    a = action.clone().requires_grad_(True)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        lowered_c = torch.autograd.grad(critic(obs, action), list(critic.parameters()), grad_q)
        lowered_a = torch.autograd.grad(actor(obs), list(actor.parameters()), upstream)
        (lowered_da,) = torch.autograd.grad(critic(obs, a), a, grad_q)
        with torch.no_grad():
            fwd = manual_grad.critic_forward(critic, obs, action)
            got_c = manual_grad.critic_backward(critic, fwd, grad_q)
            got_da = manual_grad.critic_action_grad(critic, fwd, grad_q)
            pi = manual_grad.actor_forward(actor, obs)
            got_a = manual_grad.actor_backward(actor, pi, upstream)
    assert fwd.q.dtype == torch.float32 and pi.action.dtype == torch.bfloat16
    assert torch.equal(got_da, lowered_da)
    errors = []
    for got, lowered, exact in ((got_c, lowered_c, exact_c), (got_a, lowered_a, exact_a)):
        for i, (g, low, e) in enumerate(zip(got, lowered, exact)):
            assert g.dtype == torch.float32 and g.shape == e.shape
            assert torch.equal(g, low.to(g.dtype)), i
            errors.append(_relative_error(g, e))
    assert max(errors) < 0.25 and float(np.median(errors)) < 0.02


@pytest.mark.parametrize("mode", ["manual", "autograd"])
def test_bfloat16_actor_step_sees_the_critic_just_updated(mode: str) -> None:
    """Table 1's order under agent.precision=bfloat16: the actor's gradient goes through the critic after its
    step. Autocast keeps one bfloat16 copy of each parameter per context, so the updates must equal ones that
    cast every parameter afresh at every product (cache_enabled=False), and differ from ones run under a single
    context around the whole update, whose actor step would see the critic from before its step."""

    fixed, fresh, one_context = (_trained_for_bf16(mode, cache) for cache in (None, False, True))
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for p, q in zip(getattr(fixed, name).parameters(), getattr(fresh, name).parameters()):
            assert torch.equal(p, q), name
    assert any(not torch.equal(p, q) for p, q in zip(fixed.actor.parameters(), one_context.actor.parameters()))


def _trained_for_bf16(mode: str, outer_cache: bool | None) -> DDPG:
    """Five bfloat16 updates: through ``DDPG.update`` (``outer_cache`` None), or with the agent's own autocast
    turned off and the whole update run under one autocast context with its cast cache on or off."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SlowPrecisionWarning)  # this CPU's speed is not what is tested
        agent = DDPG(OBS, ACT, AgentConfig(hidden_sizes=[16, 16], gradients=mode, precision="bfloat16"), "cpu", seed=0)
    for batch in _buffer().sample_many(5, 64):
        if outer_cache is None:
            agent.update(batch)
        else:
            agent._autocast_dtype = None
            with torch.autocast("cpu", dtype=torch.bfloat16, cache_enabled=outer_cache):
                agent.update(batch)
    return agent


@pytest.mark.parametrize("mode", ["manual", "autograd"])
def test_bfloat16_updates_keep_every_state_tensor_in_float32(mode: str) -> None:
    """agent.precision=bfloat16: twenty updates leave weights, targets and Adam moments float32, the metrics
    float32, and the networks close to the float32 run's (the same data, seed and order)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SlowPrecisionWarning)  # this CPU's speed is not what is tested
        low, low_metrics = _trained(mode, precision="bfloat16")
    exact, _ = _trained(mode)
    assert low.precision.value == "bfloat16" and _manual(low) == (mode == "manual")
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for p, q in zip(getattr(low, name).parameters(), getattr(exact, name).parameters()):
            assert p.dtype == torch.float32
            assert _relative_error(p, q) < 0.05, name
    for opt in ("actor_optimizer", "critic_optimizer"):
        for state in getattr(low, opt).state.values():
            assert all(t.dtype == torch.float32 for t in state.values())
    assert all(x.dtype == torch.float32 and torch.isfinite(x) for m in low_metrics for x in m)


def test_bfloat16_warns_where_it_would_be_slow(monkeypatch: pytest.MonkeyPatch) -> None:
    from ddpg_uav.agent.fast import precision

    monkeypatch.setattr(precision, "native_bfloat16_missing", lambda device: "no bfloat16 units on this test CPU")
    with pytest.warns(SlowPrecisionWarning, match="agent.precision=bfloat16 will be slower than float32 here: no"):
        DDPG(OBS, ACT, AgentConfig(hidden_sizes=[8], precision="bfloat16"), "cpu", seed=0)
    monkeypatch.setattr(precision, "native_bfloat16_missing", lambda device: None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        DDPG(OBS, ACT, AgentConfig(hidden_sizes=[8], precision="bfloat16"), "cpu", seed=0)
        DDPG(OBS, ACT, AgentConfig(hidden_sizes=[8]), "cpu", seed=0)  # float32 never asks
    with pytest.raises(ValueError, match=r"agent.precision must be one of \['float32', 'bfloat16'\], got 'fp16'"):
        AgentConfig(precision="fp16")  # type: ignore[arg-type]
