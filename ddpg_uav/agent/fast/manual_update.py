"""The hand-derived update strategy (``agent.gradients=manual``, and ``auto`` where it applies): the gradients of
eqs. (18) and (21) from the passes of ``manual_grad.py``, nothing recorded for autograd.

``DDPG.update`` (ddpg.py) runs the same steps in the same order whichever strategy it holds; this one gives the
same gradients as ``ddpg.AutogradUpdate`` bit for bit on this CPU without the CAPS terms, to float32 rounding
with them or where ``agent.onednn_min_width`` sends a layer to oneDNN (tests/test_manual_grad.py,
tests/test_products.py), in fewer operations: docs/performance.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Optional

import torch
import torch.nn.functional as F
from torch import Tensor

from ddpg_uav.agent.fast import manual_grad
from ddpg_uav.agent.fast.products import (
    TORCH_PRODUCTS,
    describe,
    linear_shapes,
    onednn_unavailable_reason,
    update_products,
)
from ddpg_uav.agent.hyperparams import AgentConfig
from ddpg_uav.agent.networks import Networks

__all__ = ["ManualUpdate"]


class ManualUpdate:
    """``ddpg.UpdateStrategy`` by hand: forward passes that keep what their backward needs, and the chain rule.

    Args:
        nets: the agent's networks and targets.
        config: the agent's hyperparameters (the actor loss's extra terms; ``onednn_min_width``).
        smooth_generator: CAPS's spatial perturbations (``agent.extras.smooth_spatial`` > 0), drawn as autograd
            draws them.
        autocast: the update runs under bfloat16 autocast (``agent.precision``): products stay torch's.
        device: where the networks live (oneDNN takes CPU float32 products only).
    """

    def __init__(
        self,
        nets: Networks,
        config: AgentConfig,
        smooth_generator: Optional[torch.Generator],
        autocast: bool,
        device: torch.device,
    ) -> None:
        self.nets, self.config, self.device, self.autocast = nets, config, device, autocast
        self._smooth_gen = smooth_generator
        self._smoothing = config.smoothing()
        self.products = update_products(config.onednn_min_width, device, autocast)

    def target_action(self, obs: Tensor) -> Tensor:
        return manual_grad.actor_forward(self.nets.actor_target, obs, self.products).action

    def target_q(self, obs: Tensor, action: Tensor) -> Tensor:
        return manual_grad.critic_forward(self.nets.critic_target, obs, action, self.products).q

    @torch.no_grad()
    def critic_gradients(self, obs: Tensor, actions: Tensor, y: Tensor) -> tuple[Tensor, Tensor, Sequence[Tensor]]:
        """Eq. (18)'s loss mean (Q - y)^2 (``ddpg.critic_loss``), Q, and the gradient: d/dQ of the loss is
        2 (Q - y) / B, back through the critic."""
        fwd = manual_grad.critic_forward(self.nets.critic, obs, actions, self.products)
        loss = F.mse_loss(fwd.q, y)
        grads = manual_grad.critic_backward(self.nets.critic, fwd, (fwd.q - y).mul_(2.0 / obs.shape[0]), self.products)
        return loss, fwd.q, grads

    @torch.no_grad()
    def actor_gradients(self, obs: Tensor, next_obs: Tensor) -> tuple[Tensor, Sequence[Tensor]]:
        """Eq. (21)'s loss -mean Q(s, mu(s)) and the actor's gradient: d/dQ is -1 / B, back through the critic to a,
        then the actor; the extras' action gradients (CAPS, the action penalty) join it at mu(s), and the logged
        loss stays (21)'s."""
        actor, critic, p, x = self.nets.actor, self.nets.critic, self.products, self.config.extras
        n = obs.shape[0]
        pi = manual_grad.actor_forward(actor, obs, p)
        q_pi = manual_grad.critic_forward(critic, obs, pi.action, p)
        loss = q_pi.q.mean().neg()
        grad_action = manual_grad.critic_action_grad(critic, q_pi, q_pi.q.new_full((n,), -1.0 / n), p)
        others: list[tuple[manual_grad.ActorPass, Tensor]] = []
        if self._smoothing:  # CAPS: the passes on s' and s + sigma eps, and their terms' gradient at mu(s)
            grad_mu, others = manual_grad.smoothness_action_grads(
                actor, pi, next_obs, x.smooth_temporal, x.smooth_spatial, x.smooth_sigma, self._smooth_gen, p
            )
            grad_action = grad_action + grad_mu
        if x.action_l2 > 0:  # d/dmu of weight * mean(mu^2)
            grad_action = grad_action + pi.action.mul(2.0 * x.action_l2 / pi.action.numel())
        grads = manual_grad.actor_backward(actor, pi, grad_action, p)
        for fwd_other, grad_other in others:
            torch._foreach_add_(grads, manual_grad.actor_backward(actor, fwd_other, grad_other, p))
        return loss, grads

    def describe_products(self) -> Optional[str]:
        if self.autocast:
            why_not = "agent.precision=bfloat16 leaves the kernels to autocast"
        elif self.products is TORCH_PRODUCTS:  # the reason update_products found, asked again only here
            why_not = onednn_unavailable_reason(self.device) or ""
        else:
            why_not = ""  # oneDNN takes the wide layers: describe names them, no reason needed
        shapes = linear_shapes(self.nets.actor, self.nets.critic)
        return describe(self.config.onednn_min_width, self.products, shapes, why_not)
