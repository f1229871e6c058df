"""The hand-derived passes of ``ddpg_uav.agent.manual_grad`` against autograd, and DDPG's use of them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ddpg_uav.agent import manual_grad
from ddpg_uav.agent.buffer import ReplayBuffer
from ddpg_uav.agent.ddpg import DDPG, AgentConfig, GradientMode
from ddpg_uav.agent.networks import Actor, Critic

OBS, ACT, B = 3, 2, 32
NETS = [(act, ai, hs) for act in ("relu", "tanh") for ai in ("first", "second") for hs in ([8], [16, 16], [8, 8, 8])]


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


def _trained(mode: str, **kw) -> tuple[DDPG, list]:
    rng = np.random.default_rng(0)
    n = 2000
    obs = rng.uniform(-1, 1, (n, OBS)).astype(np.float32)
    act = rng.uniform(-1, 1, (n, ACT)).astype(np.float32)
    rew = rng.standard_normal(n).astype(np.float32)
    term = rng.random(n) < 0.1
    buf = ReplayBuffer(n, OBS, ACT, torch.device("cpu"), seed=0)
    buf.add(obs, act, rew, np.roll(obs, 1, axis=0), term)
    agent = DDPG(OBS, ACT, AgentConfig(hidden_sizes=[16, 16], gradients=mode, **kw), "cpu", seed=0)
    metrics = [agent.update(b) for b in buf.sample_many(20, 64)]
    return agent, metrics


@pytest.mark.parametrize(
    "kw", [{}, {"action_input": "second", "activation": "tanh"}, {"max_grad_norm": 0.5, "weight_decay": 1e-2}]
)
def test_manual_update_equals_autograd_update(kw) -> None:
    """Twenty full updates (eqs. 18, 21, 23 with Adam) give the same networks, moments and metrics either way,
    bit for bit: the hand-derived passes call the kernels autograd calls, in the same order."""
    manual, m_metrics = _trained("manual", **kw)
    auto, a_metrics = _trained("autograd", **kw)
    assert manual._manual and not auto._manual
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
    assert not agent._manual
    assert all(torch.isfinite(v).all() for m in metrics for v in m)


def test_training_restores_the_callers_torch_settings(tmp_path, monkeypatch) -> None:
    """train() flushes subnormals and sets threads for its own run only (train.flush_denormal, torch_threads)."""
    from hydra import compose, initialize_config_dir

    from ddpg_uav.config import CONFIG_DIR, register_configs, validate
    from ddpg_uav.train import flush_denormal_enabled, train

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
                ],
            )
        )
    threads = torch.get_num_threads()
    assert not flush_denormal_enabled()
    seen = {}
    import ddpg_uav.trainer as trainer_module

    original = trainer_module.make_agent

    def spy(*args, **kwargs):  # the agent is built inside the run: record the settings in force there
        seen.update(flush=flush_denormal_enabled(), threads=torch.get_num_threads())
        return original(*args, **kwargs)

    monkeypatch.setattr(trainer_module, "make_agent", spy)
    train(cfg, tmp_path)
    assert seen == {"flush": True, "threads": 1}
    assert not flush_denormal_enabled() and torch.get_num_threads() == threads
