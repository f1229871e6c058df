"""The research extras beyond the paper's DDPG, as the terms they add to its losses (each off by default; the
``ResearchExtras`` fields, ``agent.extras.*``, that switch them on are named in each docstring).

  smoothed_target_action  TD3's target policy smoothing in eq. (18)'s target (``agent.extras.target_noise``)
  smoothness_penalty      CAPS's temporal and spatial terms of the actor loss (``agent.extras.smooth_*``)
  action_penalty          the action penalty of the actor loss (``agent.extras.action_l2``)
  preactivation_penalty   the pull on the actor's output before its tanh (``agent.extras.preactivation_l2``)
The other extras are not loss terms: n-step returns (``agent.extras.n_steps``) live in ``nstep.py``, the
symmetric actor (``agent.extras.symmetric_actor``) in ``networks.py``. ``ddpg.AutogradUpdate`` adds these terms to
eqs. (18) and (21); ``fast/manual_update.py`` takes the gradients of the CAPS and action terms by hand.
"""

from __future__ import annotations

from typing import Optional

import torch
from torch import nn

__all__ = ["action_penalty", "preactivation_penalty", "smoothed_target_action", "smoothness_penalty"]


def smoothed_target_action(
    action: torch.Tensor, sigma: float, noise_clip: float, generator: torch.Generator
) -> torch.Tensor:
    """TD3's target policy smoothing (Fujimoto et al. 2018, eq. 14), for eq. (18)'s mu'(s'):

        a' = clip(mu'(s') + clip(eps, -c, c), -1, 1),   eps ~ N(0, sigma^2)

    the actor's tanh range being [-1, 1]. It fits Q' to a neighbourhood of the target action rather than one
    point, so a critic cannot reward a needle in the action (Fujimoto et al., section 5.3).
    """
    eps = torch.randn(action.shape, generator=generator, device=action.device, dtype=action.dtype)
    return action.add(eps.mul_(sigma).clamp_(-noise_clip, noise_clip)).clamp_(-1.0, 1.0)


def action_penalty(actions: torch.Tensor, weight: float) -> torch.Tensor:
    """The action penalty of OpenAI Baselines' HER DDPG (Andrychowicz et al., 2017): weight * mean(mu(s)^2)
    over the batch and the action's entries, for actions in [-1, 1]. Added to eq. (21)'s loss it pulls the
    command towards 0 wherever the critic's gradient in the action is weaker than 2 weight mu."""
    return actions.float().square().mean().mul(weight)


def preactivation_penalty(preactivations: torch.Tensor, weight: float, bound: float = 0.0) -> torch.Tensor:
    """rlkit's DDPG pre-activation penalty (``policy_pre_activation_weight``): weight * mean over the batch of
    sum_i z_i(s)^2, z the actor's output before its tanh. Added to eq. (21)'s loss its gradient 2 weight z / B
    reaches the actor however saturated the tanh, where the action's own gradient is scaled by 1 - mu^2 ~ 0.
    With ``bound`` > 0 only the part of abs(z) beyond the bound counts: weight * mean sum max(abs(z) - bound, 0)^2."""
    z = preactivations.float()
    excess = z if bound <= 0 else (z.abs() - bound).clamp_min(0.0)
    return excess.square().sum(dim=-1).mean().mul(weight)


def smoothness_penalty(
    observations: torch.Tensor,
    next_observations: torch.Tensor,
    actor: nn.Module,
    temporal: float,
    spatial: float,
    sigma: float,
    generator: Optional[torch.Generator],
) -> torch.Tensor:
    """CAPS (Mysore et al., 2021, "Regularizing action policies for smooth control with reinforcement learning"):
    temporal * mean ||mu(s) - mu(s')||_2 + spatial * mean ||mu(s) - mu(s_bar)||_2, s_bar ~ N(s, sigma^2 I).

    Added to eq. (21)'s loss it makes the actor pay for a command that changes from one decision to the next
    (temporal) or between nearby states (spatial); the critic and the env's reward are untouched. A term whose
    weight is 0 is not computed (and draws nothing from ``generator``).
    """
    mu = actor(observations)
    total = mu.new_zeros(())
    if temporal > 0:
        total = total + temporal * torch.linalg.vector_norm(mu - actor(next_observations), dim=-1).mean()
    if spatial > 0:
        noise = torch.randn(
            observations.shape, generator=generator, device=observations.device, dtype=observations.dtype
        )
        total = total + spatial * torch.linalg.vector_norm(mu - actor(observations + sigma * noise), dim=-1).mean()
    return total
