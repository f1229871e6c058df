"""``ddpg_uav.agent.fast.adam``: one Adam step from given gradients, against ``torch.optim.Adam.step`` and
``clip_grad_norm_``, and the agent's use of it (the optimizers' state stays Adam's checkpoint format)."""

from __future__ import annotations

import copy

import pytest
import torch
from test_ddpg import random_batch  # the minibatch of the DDPG update tests
from torch import nn

from ddpg_uav.agent.ddpg import DDPG, AgentConfig, critic_loss, td_target
from ddpg_uav.agent.fast.adam import AdamStep, check_state_shapes, fused_adam_supported

CPU = torch.device("cpu")


def _net_and_grads(seed: int) -> tuple[nn.Module, list[list[torch.Tensor]]]:
    gen = torch.Generator().manual_seed(seed)
    net = nn.Sequential(nn.Linear(5, 7), nn.Tanh(), nn.Linear(7, 2))
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen))
    grads = [[torch.randn(p.shape, generator=gen) for p in net.parameters()] for _ in range(4)]
    return net, grads


@pytest.mark.parametrize("kind", ["fused", "foreach"])
@pytest.mark.parametrize("max_norm", [None, 0.5])
def test_adam_step_is_torch_adam_step_bit_for_bit(kind: str, max_norm: float | None) -> None:
    """Four steps from the same gradients: AdamStep (clipping first where asked) against zero_grad / .grad /
    clip_grad_norm_ / Optimizer.step, the same weights and moments, bit for bit."""
    if kind == "fused" and not fused_adam_supported(CPU):
        pytest.skip("this torch has no fused CPU Adam")
    mine, grads = _net_and_grads(0)
    theirs = copy.deepcopy(mine)
    options = {kind: True}
    step = AdamStep(torch.optim.Adam(mine.parameters(), lr=1e-2, weight_decay=1e-3, **options), max_norm)
    optimizer = torch.optim.Adam(theirs.parameters(), lr=1e-2, weight_decay=1e-3, **options)
    for g in grads:
        step([x.clone() for x in g])
        for p, x in zip(theirs.parameters(), g):
            p.grad = x.clone()
        if max_norm is not None:
            nn.utils.clip_grad_norm_(theirs.parameters(), max_norm)
        optimizer.step()
    for p, q, moment in zip(mine.parameters(), theirs.parameters(), step.exp_avg_sqs):
        assert torch.equal(p, q)
        assert torch.equal(moment, optimizer.state[q]["exp_avg_sq"])
        assert float(optimizer.state[q]["step"]) == 4.0


def test_adam_step_refuses_what_it_does_not_implement() -> None:
    net = nn.Linear(2, 1)
    with pytest.raises(ValueError, match="plain Adam"):
        AdamStep(torch.optim.Adam(net.parameters(), amsgrad=True))
    groups = [{"params": [net.weight]}, {"params": [net.bias]}]
    with pytest.raises(ValueError, match="one param group, got 2"):
        AdamStep(torch.optim.Adam(groups))


def test_check_state_shapes_names_a_moment_of_the_wrong_shape() -> None:
    net = nn.Linear(3, 2)
    optimizer = torch.optim.Adam(net.parameters())
    AdamStep(optimizer)  # creates the state
    optimizer.state[net.weight]["exp_avg"] = torch.zeros(4, 4)
    with pytest.raises(ValueError, match=r"^critic_optimizer exp_avg of parameter 0 has shape \(4, 4\)"):
        check_state_shapes("critic_optimizer", optimizer)


def test_adam_step_counts_stay_per_parameter_adam_state() -> None:
    """The step counters shared as views of one tensor (speed) still behave as Adam's per-parameter state:
    update() counts once, Optimizer.step() counts once, and the state_dict round trip keeps the values."""
    cfg = AgentConfig(hidden_sizes=[8, 8])
    agent = DDPG(3, 1, cfg, CPU, seed=0)
    agent.update(random_batch(torch.Generator().manual_seed(0)))
    opt = agent.actor_optimizer
    assert all(float(opt.state[p]["step"]) == 1.0 for p in agent.actor.parameters())
    for p in agent.actor.parameters():
        p.grad = torch.zeros_like(p)
    opt.step()
    assert all(float(opt.state[p]["step"]) == 2.0 for p in agent.actor.parameters())
    for p in agent.actor.parameters():
        p.grad = None
    other = DDPG(3, 1, cfg, CPU, seed=1)
    other.load_state_dict(agent.state_dict())
    other.update(random_batch(torch.Generator().manual_seed(1)))
    assert all(float(other.actor_optimizer.state[p]["step"]) == 3.0 for p in other.actor.parameters())
    assert all(float(other.critic_optimizer.state[p]["step"]) == 2.0 for p in other.critic.parameters())


@pytest.mark.parametrize("gradients,batch_norm", [("autograd", False), ("autograd", True), ("manual", False)])
def test_foreach_adam_fallback_updates_like_torch_adam(monkeypatch, gradients: str, batch_norm: bool) -> None:
    """Where fused CPU Adam is missing (torch < 2.4, or a device without it) the agent falls back to foreach
    Adam. Its update must run in every gradient mode and step the weights exactly as torch.optim.Adam does."""
    monkeypatch.setattr("ddpg_uav.agent.fast.adam.fused_adam_supported", lambda device: False)
    cfg = AgentConfig(hidden_sizes=[8, 8], gradients=gradients, batch_norm=batch_norm)
    agent = DDPG(3, 1, cfg, CPU, seed=0)
    assert not agent.critic_optimizer.param_groups[0]["fused"]
    reference = copy.deepcopy(agent.critic)
    batch = random_batch(torch.Generator().manual_seed(0))
    # the same critic step by the book: autograd gradients of eq. (18) into torch.optim.Adam (foreach)
    y = td_target(
        batch.rewards, batch.terminations, batch.next_observations, agent.actor_target, agent.critic_target, cfg.gamma
    )
    optimizer = torch.optim.Adam(reference.parameters(), lr=cfg.critic_lr, foreach=True)
    reference.train()
    critic_loss(reference(batch.observations, batch.actions), y).backward()
    optimizer.step()
    agent.update(batch)
    for mine, theirs in zip(agent.critic.parameters(), reference.parameters()):
        torch.testing.assert_close(mine, theirs, rtol=1e-6, atol=1e-7)
    assert all(float(agent.actor_optimizer.state[p]["step"]) == 1.0 for p in agent.actor.parameters())
