"""The actor and critic MLPs of N members at once: every weight stacked on a leading member axis, every layer one
batched product (``torch.baddbmm`` / ``torch.bmm`` over (N, B, in) inputs and (N, out, in) weights).

Why: at DDPG's sizes one update is mostly fixed per-operation cost (``manual_grad.py``, docs/performance.md), so N
members' updates as N separate chains of small kernels cost N times one. Stacked, the N members' layer is one
kernel call, and the fixed cost is paid once. The members never mix: member k's rows meet member k's weights only.

A network is the list of its stacked parameters in ``Actor.parameters()`` / ``Critic.parameters()`` order (hidden
weight (N, out, in), hidden bias (N, out), ..., output weight, output bias), so that member k's slice of each
is that member's parameter exactly. The maths is ``networks.py``'s; the hand-derived backward passes are
``manual_grad.py``'s chain rule with a member axis in front (same notation: layer input ``x``, pre-activation
``z = x W^T + b``, output ``h = act(z)``). ``inplace=True`` (the hand-derived path and acting, nothing recorded)
activates in place; autograd's path passes ``inplace=False``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor

from ddpg_uav.agent.networks import Activation

__all__ = [
    "HAND_DERIVED",
    "StackedActorPass",
    "StackedCriticPass",
    "actor_backward",
    "actor_forward",
    "critic_action_grad",
    "critic_backward",
    "critic_forward",
    "linear",
]

# The activations of networks.py, by value: the same torch functions, so the same kernels.
_FUNCTIONAL: dict[str, Callable[[Tensor], Tensor]] = {
    Activation.RELU.value: torch.relu,
    Activation.TANH.value: torch.tanh,
    Activation.ELU.value: F.elu,
    Activation.SILU.value: F.silu,
    Activation.LEAKY_RELU.value: F.leaky_relu,
}
_IN_PLACE: dict[str, Callable[[Tensor], Tensor]] = {
    Activation.RELU.value: torch.relu_,
    Activation.TANH.value: torch.tanh_,
}
HAND_DERIVED = (Activation.RELU.value, Activation.TANH.value)  # the activations the backward passes cover

_threshold_backward = torch.ops.aten.threshold_backward.default
_tanh_backward = torch.ops.aten.tanh_backward.default


def activation(name: Activation | str, inplace: bool) -> Callable[[Tensor], Tensor]:
    """The hidden nonlinearity ``name``: in place where ``inplace`` and one exists, else the functional one."""
    value = Activation(name).value
    return _IN_PLACE[value] if inplace and value in _IN_PLACE else _FUNCTIONAL[value]


def linear(x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
    """Every member's x W^T + b in one call: (N, B, in), (N, out, in), (N, out) -> (N, B, out)."""
    return torch.baddbmm(bias.unsqueeze(1), x, weight.transpose(1, 2))


def _layers(params: Sequence[Tensor]) -> list[tuple[Tensor, Tensor]]:
    return [(params[i], params[i + 1]) for i in range(0, len(params), 2)]


def _activation_backward(grad_out: Tensor, out: Tensor, relu: bool) -> Tensor:
    """dL/dz from dL/dh and h = act(z): ReLU passes where h > 0, tanh scales by 1 - h^2."""
    return _threshold_backward(grad_out, out, 0) if relu else _tanh_backward(grad_out, out)


def _is_relu(name: Activation | str) -> bool:
    return Activation(name).value == Activation.RELU.value


class StackedActorPass(NamedTuple):
    """mu(s) (N, B, action_dim) and every layer's input (``inputs[0]`` is s, ``inputs[-1]`` the last hidden output)."""

    action: Tensor
    inputs: list[Tensor]


class StackedCriticPass(NamedTuple):
    """Q(s, a) (N, B), every layer's input (the action concatenated where it enters) and every hidden output."""

    q: Tensor
    inputs: list[Tensor]
    hidden: list[Tensor]


def actor_forward(params: Sequence[Tensor], obs: Tensor, act: Activation | str, inplace: bool) -> StackedActorPass:
    """mu(s) = tanh(W_out h_L + b_out), h_i = act(W_i x_i + b_i) for every member: (N, B, obs_dim) -> (N, B, A)."""
    fn = activation(act, inplace)
    *hidden, (w_out, b_out) = _layers(params)
    inputs = [obs]
    x = obs
    for w, b in hidden:
        x = fn(linear(x, w, b))
        inputs.append(x)
    z = linear(x, w_out, b_out)
    return StackedActorPass(z.tanh_() if inplace else torch.tanh(z), inputs)


def actor_backward(
    params: Sequence[Tensor], fwd: StackedActorPass, grad_action: Tensor, act: Activation | str
) -> list[Tensor]:
    """dL/dtheta^mu of every member from dL/da (N, B, A), stacked in ``params``' order."""
    relu = _is_relu(act)
    layers = _layers(params)
    n = len(layers) - 1
    dz = _tanh_backward(grad_action, fwd.action)
    out_grads = [torch.bmm(dz.transpose(1, 2), fwd.inputs[n]), dz.sum(1)]
    dx = torch.bmm(dz, layers[n][0])
    grads: list[Tensor] = []
    for i in range(n - 1, -1, -1):
        dz = _activation_backward(dx, fwd.inputs[i + 1], relu)
        grads[:0] = [torch.bmm(dz.transpose(1, 2), fwd.inputs[i]), dz.sum(1)]
        if i > 0:
            dx = torch.bmm(dz, layers[i][0])
    return grads + out_grads


def critic_forward(
    params: Sequence[Tensor], obs: Tensor, action: Tensor, action_layer: int, act: Activation | str, inplace: bool
) -> StackedCriticPass:
    """Q(s, a) of every member, (N, B, obs_dim), (N, B, A) -> (N, B); the action joins the input of layer
    ``action_layer`` (0: the paper's [s, a]; 1: Lillicrap et al.; the number of hidden layers: the output layer)."""
    fn = activation(act, inplace)
    *hidden, (w_out, b_out) = _layers(params)
    inputs: list[Tensor] = []
    outputs: list[Tensor] = []
    x = obs
    for i, (w, b) in enumerate(hidden):
        if i == action_layer:
            x = torch.cat((x, action), dim=2)
        inputs.append(x)
        x = fn(linear(x, w, b))
        outputs.append(x)
    if action_layer == len(hidden):
        x = torch.cat((x, action), dim=2)
    inputs.append(x)
    return StackedCriticPass(linear(x, w_out, b_out).squeeze(2), inputs, outputs)


def critic_backward(
    params: Sequence[Tensor], fwd: StackedCriticPass, grad_q: Tensor, action_layer: int, act: Activation | str
) -> list[Tensor]:
    """dL/dtheta^Q of every member from dL/dQ (N, B), stacked in ``params``' order."""
    relu = _is_relu(act)
    layers = _layers(params)
    n = len(layers) - 1
    w_out = layers[n][0]  # (N, 1, in)
    g = grad_q.unsqueeze(1)  # (N, 1, B)
    grads = [torch.bmm(g, fwd.inputs[n]), grad_q.sum(1, keepdim=True)]
    dx = grad_q.unsqueeze(2) * w_out  # dL/d inputs[n], (N, B, in)
    for i in range(n - 1, -1, -1):
        if i + 1 == action_layer:
            dx = dx[:, :, : fwd.hidden[i].shape[2]]  # drop the action columns of the concatenated input
        dz = _activation_backward(dx, fwd.hidden[i], relu)
        grads[:0] = [torch.bmm(dz.transpose(1, 2), fwd.inputs[i]), dz.sum(1)]
        if i > 0:
            dx = torch.bmm(dz, layers[i][0])
    return grads


def critic_action_grad(
    params: Sequence[Tensor],
    fwd: StackedCriticPass,
    grad_q: Tensor,
    action_layer: int,
    act: Activation | str,
    action_dim: int,
) -> Tensor:
    """dL/da (N, B, A) of every member from dL/dQ (N, B): back through the critic to its action input only (the
    whole input gradient of the layer the action joins, then its action columns, as ``manual_grad`` does)."""
    relu = _is_relu(act)
    layers = _layers(params)
    n = len(layers) - 1
    dx = grad_q.unsqueeze(2) * layers[n][0]  # dL/d inputs[n]
    for i in range(n - 1, action_layer - 1, -1):  # down to the layer whose input holds the action
        dz = _activation_backward(dx, fwd.hidden[i], relu)
        dx = torch.bmm(dz, layers[i][0])
    return dx[:, :, -action_dim:]
