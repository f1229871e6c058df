"""The research extras' loss terms (``ddpg_uav.agent.extras``) against hand values; how each changes an update is
tested with the agent in tests/test_ddpg.py and tests/test_manual_grad.py."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from ddpg_uav.agent.extras import action_penalty, preactivation_penalty, smoothed_target_action, smoothness_penalty
from ddpg_uav.agent.networks import Actor


class _Doubler(nn.Module):
    """mu(s) = 2 s[:, :1]: a differentiable 'actor' whose smoothness terms are known by hand."""

    def __init__(self) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.tensor(2.0))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.w * obs[:, :1]


def test_smoothness_penalty_is_the_caps_formula_by_hand() -> None:
    actor = _Doubler()
    obs = torch.tensor([[0.5, 0.0], [-0.25, 1.0]])
    nxt = torch.tensor([[0.0, 0.0], [0.25, 1.0]])
    # temporal: mean |2 (s - s')| = mean(1.0, 1.0) = 1.0
    assert float(smoothness_penalty(obs, nxt, actor, 0.3, 0.0, 0.1, None).detach()) == pytest.approx(0.3)
    # spatial: mean |2 sigma eps_0| with eps drawn from the generator given
    eps = torch.randn(obs.shape, generator=torch.Generator().manual_seed(5))
    expected = 0.7 * float((2 * 0.1 * eps[:, 0]).abs().mean())
    got = smoothness_penalty(obs, nxt, actor, 0.0, 0.7, 0.1, torch.Generator().manual_seed(5)).detach()
    assert float(got) == pytest.approx(expected, rel=1e-6)
    # zero weights: nothing, and nothing drawn
    gen = torch.Generator().manual_seed(5)
    assert float(smoothness_penalty(obs, nxt, actor, 0.0, 0.0, 0.1, gen).detach()) == 0.0
    assert torch.equal(gen.get_state(), torch.Generator().manual_seed(5).get_state())
    # equal actions: a finite (zero) gradient, no NaN from the norm at 0
    loss = smoothness_penalty(obs, obs, actor, 1.0, 0.0, 0.1, None)
    (grad,) = torch.autograd.grad(loss, [actor.w])
    assert float(grad) == 0.0


def test_action_penalty_is_the_weighted_mean_square_of_the_actions() -> None:
    actions = torch.tensor([[0.5, -1.0], [0.0, 0.25]])
    expected = 0.3 * (0.25 + 1.0 + 0.0 + 0.0625) / 4
    assert float(action_penalty(actions, 0.3)) == pytest.approx(expected, rel=1e-6)
    # its gradient is 2 w a / n, entry by entry
    a = actions.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(action_penalty(a, 0.3), [a])
    torch.testing.assert_close(grad, 2 * 0.3 * actions / 4)


def test_preactivation_penalty_is_rlkits_formula_and_reaches_a_saturated_actor() -> None:
    z = torch.tensor([[3.0, -1.0], [0.5, 0.0], [-20.0, 2.0]])
    expected = 0.1 * ((9.0 + 1.0) + (0.25 + 0.0) + (400.0 + 4.0)) / 3  # mean over the batch of the sum over entries
    assert float(preactivation_penalty(z, 0.1)) == pytest.approx(expected, rel=1e-6)
    leaf = z.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(preactivation_penalty(leaf, 0.1), [leaf])
    torch.testing.assert_close(grad, 2 * 0.1 * z / 3)  # 2 w z / B
    # with a bound only the excess of abs(z) counts: (3 - 2)^2 + (20 - 2)^2 here, nothing below the bound
    assert float(preactivation_penalty(z, 0.1, bound=2.0)) == pytest.approx(0.1 * (1.0 + 324.0) / 3, rel=1e-6)
    (grad,) = torch.autograd.grad(preactivation_penalty(leaf, 0.1, bound=2.0), [leaf])
    torch.testing.assert_close(grad, torch.tensor([[2 * 0.1 * 1.0 / 3, 0.0], [0.0, 0.0], [-2 * 0.1 * 18.0 / 3, 0.0]]))
    # Where the tanh saturates the action penalty's gradient vanishes and this one does not.
    actor = Actor(3, 1, [8], generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        actor.out.bias.fill_(30.0)
    obs = torch.randn(16, 3, generator=torch.Generator().manual_seed(1))
    (through_action,) = torch.autograd.grad(action_penalty(actor(obs), 1.0), [actor.out.bias])
    (through_z,) = torch.autograd.grad(preactivation_penalty(actor.preactivation(obs), 1.0), [actor.out.bias])
    assert float(through_action.abs().max()) == 0.0 and float(through_z.abs().min()) > 1.0


def test_smoothed_target_action_is_td3_eq14_by_hand() -> None:
    action = torch.tensor([[0.0], [0.9], [-0.95], [0.2]])
    gen = torch.Generator().manual_seed(3)
    eps = torch.randn(action.shape, generator=torch.Generator().manual_seed(3))
    expected = [min(1.0, max(-1.0, float(a) + min(0.5, max(-0.5, 0.4 * float(e))))) for a, e in zip(action, eps)]
    got = smoothed_target_action(action, 0.4, 0.5, gen)
    torch.testing.assert_close(got.flatten(), torch.tensor(expected))
    assert float(got.abs().max()) <= 1.0
    assert torch.equal(action, torch.tensor([[0.0], [0.9], [-0.95], [0.2]]))  # the target actor's output untouched
    # a large sigma: every perturbation is clipped at c
    wide = smoothed_target_action(torch.zeros(1000, 1), 1e6, 0.3, torch.Generator().manual_seed(0))
    assert torch.equal(wide.abs(), torch.full((1000, 1), 0.3)) and 0 < int((wide > 0).sum()) < 1000
