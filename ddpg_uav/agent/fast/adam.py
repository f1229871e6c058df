"""One Adam step of ``DDPG.update`` from gradients it already holds, and the gradient-norm clipping before it.

Why: the update takes its gradients from ``torch.autograd.grad`` or the hand-derived passes, never into ``.grad``
fields, and at DDPG's sizes ``Optimizer.step``'s per-step Python bookkeeping is a measurable part of an update
(docs/performance.md). :class:`AdamStep` calls the Adam kernel directly: the same maths and the same state as
``optimizer.step()``, so ``optimizer.state_dict()`` stays the checkpoint format (tests/test_adam.py checks it
against ``torch.optim.Adam.step`` bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Optional

import torch
from torch import Tensor, nn
from torch.optim.adam import adam as _functional_adam

__all__ = ["AdamStep", "adam_options", "check_state_shapes", "clip_grad_norm_", "fused_adam_supported"]


def fused_adam_supported(device: torch.device) -> bool:
    """Fused Adam exists for CUDA, and for CPU since torch 2.4; probe once rather than parse versions."""
    if device.type == "cuda":
        return True
    try:
        p = nn.Parameter(torch.zeros(1, device=device))
        p.grad = torch.zeros(1, device=device)
        torch.optim.Adam([p], fused=True).step()
        return True
    except (RuntimeError, TypeError):
        return False


def adam_options(device: torch.device) -> dict[str, Any]:
    """``torch.optim.Adam``'s keywords on ``device``: fused (one kernel for all tensors of a network) where it
    exists, foreach otherwise."""
    return {"fused": True} if fused_adam_supported(device) else {"foreach": True}


def clip_grad_norm_(grads: Sequence[Tensor], max_norm: float) -> None:
    """Scale ``grads`` in place to a total 2-norm of at most ``max_norm`` (clip_grad_norm_'s maths, no sync)."""
    total = torch.nn.utils.get_total_norm(grads, 2.0, foreach=True)
    torch._foreach_mul_(list(grads), torch.clamp(max_norm / (total + 1e-6), max=1.0))


def check_state_shapes(name: str, optimizer: torch.optim.Optimizer) -> None:
    """ValueError (one line) if a loaded moment tensor does not have its parameter's shape (Adam does not check)."""
    for group in optimizer.param_groups:
        for index, param in enumerate(group["params"]):
            for key, value in optimizer.state.get(param, {}).items():
                if isinstance(value, Tensor) and value.dim() > 0 and value.shape != param.shape:
                    raise ValueError(
                        f"{name} {key} of parameter {index} has shape {tuple(value.shape)}, "
                        f"the parameter {tuple(param.shape)}"
                    )


class AdamStep:
    """Apply one ``torch.optim.Adam`` step with given gradients (clipped first to ``max_grad_norm`` when set).

    Same maths and same state as ``optimizer.step()`` (so ``optimizer.state_dict()`` stays the checkpoint
    format, and ``param_groups[0]["lr"]`` changes take effect), without the per-step Python bookkeeping of
    ``Optimizer.step`` and without ``.grad`` fields (with autograd.grad: measured 0.2-0.5 ms faster per update than
    zero_grad / backward / step on this CPU, same weights bit for bit). The state is created up front exactly as
    ``Adam`` creates it lazily on its first step. Build a new one after ``optimizer.load_state_dict``, which
    replaces the state tensors.
    """

    def __init__(self, optimizer: torch.optim.Adam, max_grad_norm: Optional[float] = None) -> None:
        if len(optimizer.param_groups) != 1:
            raise ValueError(f"optimizer must have one param group, got {len(optimizer.param_groups)}")
        self.group = optimizer.param_groups[0]
        if self.group["amsgrad"] or self.group["maximize"] or self.group["capturable"] or self.group["differentiable"]:
            raise ValueError("optimizer must be plain Adam (no amsgrad, maximize, capturable, differentiable)")
        self.max_grad_norm = max_grad_norm
        self.params: list[Tensor] = list(self.group["params"])
        self.fused = bool(self.group["fused"])
        self.foreach = bool(self.group["foreach"]) if not self.fused else False
        fused = self.fused
        for p in self.params:
            state = optimizer.state[p]
            if not state:
                # As Adam._init_group: a 0-d float32 step on the param's device for fused, on the CPU otherwise.
                state["step"] = torch.zeros((), dtype=torch.float32, device=p.device) if fused else torch.tensor(0.0)
                state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
        self.exp_avgs = [optimizer.state[p]["exp_avg"] for p in self.params]
        self.exp_avg_sqs = [optimizer.state[p]["exp_avg_sq"] for p in self.params]
        self._step_counts: Optional[Tensor] = None
        if self.fused:
            # Every parameter's 0-d `step` becomes a view of one 1-d tensor, so that counting a step is one
            # add_ instead of _foreach_add_ over 0-d tensors, which on the CPU falls back to one add_ and one
            # scalar conversion per tensor (measured ~45 us of the ~65 us of a [64,64] Adam step). The values,
            # their dtype and device, and the state_dict format are unchanged; Optimizer.step() still works
            # (it adds 1 to each view once).
            steps = [optimizer.state[p]["step"] for p in self.params]
            counts = torch.stack([s.detach().to(torch.float32) for s in steps]).to(self.params[0].device)
            for i, p in enumerate(self.params):
                optimizer.state[p]["step"] = counts[i]
            self._step_counts = counts
        self.steps = [optimizer.state[p]["step"] for p in self.params]

    @torch.no_grad()  # the autograd update calls this with grad mode on; Adam's in-place updates must not record
    def __call__(self, grads: Sequence[Tensor]) -> None:
        if self.max_grad_norm is not None:
            clip_grad_norm_(grads, self.max_grad_norm)
        if self.fused and not self.group.get("decoupled_weight_decay", False):
            self._fused(list(grads))
        else:
            self._functional(list(grads))

    def _fused(self, grads: list[Tensor]) -> None:
        """What torch.optim.adam._fused_adam does for one device and dtype, minus its regrouping and checks:
        measured 60-200 us faster per DDPG update than the public functional adam() of :meth:`_functional`."""
        g = self.group
        beta1, beta2 = g["betas"]
        assert self._step_counts is not None
        self._step_counts.add_(1)
        torch._fused_adam_(
            self.params,
            grads,
            self.exp_avgs,
            self.exp_avg_sqs,
            [],
            self.steps,
            amsgrad=False,
            lr=g["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=g["weight_decay"],
            eps=g["eps"],
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )

    def _functional(self, grads: list[Tensor]) -> None:
        g = self.group
        beta1, beta2 = g["betas"]
        _functional_adam(
            self.params,
            grads,
            self.exp_avgs,
            self.exp_avg_sqs,
            [],
            self.steps,
            foreach=self.foreach,
            fused=self.fused,
            amsgrad=False,
            beta1=beta1,
            beta2=beta2,
            lr=g["lr"],
            weight_decay=g["weight_decay"],
            eps=g["eps"],
            maximize=False,
            # only where set: the keyword is newer than the oldest torch pyproject allows
            **({"decoupled_weight_decay": True} if g.get("decoupled_weight_decay") else {}),  # type: ignore[arg-type]
        )
