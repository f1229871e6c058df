"""Hand-derived forward and backward passes of the actor and critic MLPs, for ``DDPG.update``.

Why: at the sizes DDPG uses, an update is dominated by per-operation overhead, not arithmetic
(docs/performance.md: a [64, 64] update is ~1.9 ms through autograd, of which the matrix work is a few
microseconds). Autograd records every op, builds a graph and walks it back, several Python and C++ calls per
op. Written by hand the same gradients are a short chain of ``addmm`` / ``mm`` / activation-backward
kernels, nothing recorded.

The maths is the chain rule of the networks in ``networks.py`` and nothing else; tests/test_manual_grad.py
checks every gradient against ``torch.autograd.grad`` and one full update against the autograd update.

Notation, one MLP layer i: input ``x_i`` (B, in), pre-activation ``z_i = x_i W_i^T + b_i``, output
``h_i = act(z_i)``. Given ``dL/dh_i``: ``dz_i = act'(.) * dL/dh_i``, ``dL/dW_i = dz_i^T x_i``,
``dL/db_i = sum_b dz_i``, ``dL/dx_i = dz_i W_i``. The activations' derivatives are written in terms of the
outputs (ReLU: h > 0; tanh: 1 - h^2), so only the outputs are kept.

Supported: no batch norm, ReLU or tanh hidden layers, either action input of the critic (the first or the
second layer). :func:`unsupported_reason` says why anything else is not. The CAPS smoothness terms
(:func:`smoothness_action_grads`) are covered too, but not bit for bit: autograd sums the parameter gradients of
its separate actor passes in its own order, where the hand-derived path adds the terms' action gradients to the
Q term's before one backward pass through mu(s); the two agree to float32 rounding (tests/test_manual_grad.py).

Under ``torch.autocast(dtype=bfloat16)`` (``agent.precision=bfloat16``) the ``addmm`` / ``mm`` products run in
bfloat16 and the layer outputs are bfloat16, as autograd would see them; the products autocast leaves alone
(the critic's 1-wide output layer: ``addmv``, ``mv``, ``outer``) run in float32, a gradient meets a bfloat16
activation in bfloat16 (autocast's own backward does the same), and the returned parameter gradients are
cast to the parameters' dtype. In float32 every one of these casts is a no-op, so the float32 update is the
one tested against autograd bit for bit.

Every layer's three products (``x W^T + b``, ``dz^T x``, ``dz W``) go through a :class:`MatrixProducts`
(``products.py``): torch's own ``addmm`` / ``mm`` by default, the kernels autograd uses; the update may send
its wide layers to oneDNN instead (``agent.onednn_min_width``), the same maths rounded in another order.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import torch
from torch import Tensor

from ddpg_uav.agent.fast.products import TORCH_PRODUCTS, MatrixProducts
from ddpg_uav.agent.networks import Activation, Actor, Critic

__all__ = [
    "ActorPass",
    "CriticPass",
    "MANUAL_ACTIVATIONS",
    "actor_backward",
    "actor_forward",
    "critic_action_grad",
    "critic_backward",
    "critic_forward",
    "smoothness_action_grads",
    "unsupported_reason",
]

MANUAL_ACTIVATIONS = (Activation.RELU, Activation.TANH)

_threshold_backward = torch.ops.aten.threshold_backward.default
_tanh_backward = torch.ops.aten.tanh_backward.default


def unsupported_reason(activation: Activation | str, batch_norm: bool) -> Optional[str]:
    """None when the hand-derived passes cover this network configuration, else why not (one phrase)."""
    if batch_norm:
        return "batch_norm=true (batch statistics couple the samples; autograd handles them)"
    if Activation(activation) not in MANUAL_ACTIVATIONS:
        return f"activation={Activation(activation).value} (hand-derived: {[a.value for a in MANUAL_ACTIVATIONS]})"
    return None


def _activate_(z: Tensor, relu: bool) -> Tensor:
    return z.relu_() if relu else z.tanh_()


def _activation_backward(grad_out: Tensor, out: Tensor, relu: bool) -> Tensor:
    """dL/dz from dL/dh and h = act(z): ReLU passes where h > 0, tanh scales by 1 - h^2."""
    return _threshold_backward(grad_out, out, 0) if relu else _tanh_backward(grad_out, out)


class ActorPass(NamedTuple):
    """mu(s) and what its backward needs: every layer's input (``inputs[0]`` is s, ``inputs[-1]`` the last
    hidden output)."""

    action: Tensor
    inputs: list[Tensor]


class CriticPass(NamedTuple):
    """Q(s, a) and what its backward needs: every layer's input (with the action concatenated where it
    enters) and every hidden layer's output."""

    q: Tensor
    inputs: list[Tensor]
    hidden: list[Tensor]


def _like(x: Tensor, ref: Tensor) -> Tensor:
    """``x`` in ``ref``'s dtype (``x`` itself when they already agree)."""
    return x if x.dtype == ref.dtype else x.to(ref.dtype)


def _in_dtype(grads: list[Tensor], dtype: torch.dtype) -> list[Tensor]:
    """The gradients in the parameters' dtype (the list itself when they all are already)."""
    return grads if all(g.dtype == dtype for g in grads) else [g.to(dtype) for g in grads]


def _is_relu(net: Actor | Critic) -> bool:
    return net._act is torch.relu


def actor_forward(actor: Actor, obs: Tensor, products: MatrixProducts = TORCH_PRODUCTS) -> ActorPass:
    """mu(s) = tanh(W_out h_L + b_out), h_i = act(W_i x_i + b_i): the same maths as ``Actor.forward`` (and the
    same kernels with the default ``products``)."""
    relu = _is_relu(actor)
    inputs = [obs]
    x = obs
    for layer in actor.hidden:
        x = _activate_(products.linear(x, layer.weight, layer.bias), relu)
        inputs.append(x)
    action = products.linear(x, actor.out.weight, actor.out.bias).tanh_()
    return ActorPass(action, inputs)


def actor_backward(
    actor: Actor, fwd: ActorPass, grad_action: Tensor, products: MatrixProducts = TORCH_PRODUCTS
) -> list[Tensor]:
    """dL/dtheta^mu from dL/da, in ``actor.parameters()`` order (hidden weight, bias, ..., out weight, bias)."""
    relu = _is_relu(actor)
    layers = list(actor.hidden)
    dz = _tanh_backward(_like(grad_action, fwd.action), fwd.action)
    grads: list[Tensor] = [torch.empty(0)] * (2 * len(layers))
    out_grads = [products.weight_grad(dz, fwd.inputs[-1]), dz.sum(0)]
    dx = products.input_grad(dz, actor.out.weight)
    for i in range(len(layers) - 1, -1, -1):
        dz = _activation_backward(dx, fwd.inputs[i + 1], relu)
        grads[2 * i], grads[2 * i + 1] = products.weight_grad(dz, fwd.inputs[i]), dz.sum(0)
        if i > 0:
            dx = products.input_grad(dz, layers[i].weight)
    return _in_dtype(grads + out_grads, actor.out.weight.dtype)


def critic_forward(
    critic: Critic, obs: Tensor, action: Tensor, products: MatrixProducts = TORCH_PRODUCTS
) -> CriticPass:
    """Q(s, a) with the action concatenated at the critic's action layer: the maths of ``Critic.forward``."""
    relu = _is_relu(critic)
    k = critic._action_layer
    inputs: list[Tensor] = []
    hidden: list[Tensor] = []
    x = obs
    for i, layer in enumerate(critic.hidden):
        if i == k:
            x = torch.cat((x, action), dim=1)
        inputs.append(x)
        x = _activate_(products.linear(x, layer.weight, layer.bias), relu)
        hidden.append(x)
    if k == len(critic.hidden):
        x = torch.cat((x, action), dim=1)
    inputs.append(x)
    q = torch.addmv(critic.out.bias, _like(x, critic.out.weight), critic.out.weight.view(-1))
    return CriticPass(q, inputs, hidden)


def critic_backward(
    critic: Critic, fwd: CriticPass, grad_q: Tensor, products: MatrixProducts = TORCH_PRODUCTS
) -> list[Tensor]:
    """dL/dtheta^Q from dL/dQ (B,), in ``critic.parameters()`` order (hidden weight, bias, ..., out)."""
    relu = _is_relu(critic)
    k = critic._action_layer
    layers = list(critic.hidden)
    n = len(layers)
    out_w = torch.mv(_like(fwd.inputs[n], grad_q).t(), grad_q).unsqueeze(0)
    out_b = grad_q.sum().reshape(1)
    dx = torch.outer(grad_q, critic.out.weight.view(-1))  # dL/d inputs[n]
    grads: list[Tensor] = [torch.empty(0)] * (2 * n)
    for i in range(n - 1, -1, -1):
        if i + 1 == k:
            dx = dx[:, : fwd.hidden[i].shape[1]]  # drop the action columns of the concatenated input
        dz = _activation_backward(_like(dx, fwd.hidden[i]), fwd.hidden[i], relu)
        grads[2 * i], grads[2 * i + 1] = products.weight_grad(dz, fwd.inputs[i]), dz.sum(0)
        if i > 0:
            dx = products.input_grad(dz, layers[i].weight)
    return _in_dtype(grads + [out_w, out_b], critic.out.weight.dtype)


def critic_action_grad(
    critic: Critic, fwd: CriticPass, grad_q: Tensor, products: MatrixProducts = TORCH_PRODUCTS
) -> Tensor:
    """dL/da (B, action_dim) from dL/dQ: back through the critic to its action input only (no weight grads)."""
    relu = _is_relu(critic)
    k = critic._action_layer
    layers = list(critic.hidden)
    n = len(layers)
    w_out = critic.out.weight.view(-1)
    action_dim = critic.action_dim
    dx = torch.outer(grad_q, w_out)  # dL/d inputs[n]
    if k == n:
        return dx[:, -action_dim:]
    for i in range(n - 1, k - 1, -1):  # inputs[i + 1] holds no action here: k <= i
        dz = _activation_backward(_like(dx, fwd.hidden[i]), fwd.hidden[i], relu)
        dx = products.input_grad(dz, layers[i].weight)
        if i == k:
            # The whole input gradient, then its action columns: the product autograd computes, so the same
            # rounding (a product with the weight's action columns alone rounds differently).
            return dx[:, -action_dim:]
    raise AssertionError("unreachable: the action layer is one of the hidden layers")


def _norm_grad(difference: Tensor, weight: float) -> Tensor:
    """d/d(difference) of weight * mean_b ||difference_b||_2: weight / B * difference / ||difference||, 0 where
    the difference is 0 (autograd's subgradient there)."""
    norm = torch.linalg.vector_norm(difference, dim=-1, keepdim=True)
    return (difference / norm).masked_fill_(norm == 0, 0.0).mul_(weight / difference.shape[0])


def smoothness_action_grads(
    actor: Actor,
    pi: ActorPass,
    next_obs: Tensor,
    temporal: float,
    spatial: float,
    sigma: float,
    generator: Optional[torch.Generator],
    products: MatrixProducts = TORCH_PRODUCTS,
) -> tuple[Tensor, list[tuple[ActorPass, Tensor]]]:
    """The CAPS terms of ``extras.smoothness_penalty`` (temporal * mean ||mu(s) - mu(s')|| + spatial * mean
    ||mu(s) - mu(s + sigma eps)||) by hand, given ``pi``, the actor's pass on s: (dL/d mu(s), the passes on s'
    and s + sigma eps with dL/d of their actions). The perturbation eps is drawn from ``generator`` exactly as
    the autograd path draws it; a term whose weight is 0 is not computed and draws nothing."""
    obs = pi.inputs[0]
    mu = pi.action.float()
    grad_mu = torch.zeros_like(mu)
    others: list[tuple[ActorPass, Tensor]] = []
    if temporal > 0:
        nxt = actor_forward(actor, next_obs, products)
        g = _norm_grad(mu - nxt.action.float(), temporal)
        grad_mu += g
        others.append((nxt, g.neg()))
    if spatial > 0:
        noise = torch.randn(obs.shape, generator=generator, device=obs.device, dtype=obs.dtype)
        near = actor_forward(actor, obs + sigma * noise, products)
        g = _norm_grad(mu - near.action.float(), spatial)
        grad_mu += g
        others.append((near, g.neg()))
    return grad_mu, others
