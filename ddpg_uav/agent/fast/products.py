"""Which kernels multiply the matrices of the hand-derived update (``manual_grad.py``): torch's own or oneDNN's.

Why: torch's x86 CPU wheels multiply float32 matrices with MKL, and MKL takes its AVX2 code path on AMD CPUs even
where they have AVX-512 (Zen 4, Zen 5). oneDNN, which every such wheel also carries, picks its kernels from the
CPU's features. On the 2-core AMD EPYC Zen 5 box of docs/performance.md a 256 x 256 x 256 product takes about
half the time through oneDNN, and a [256, 256] update 0.6-0.7x; at 64-96 wide oneDNN's fixed cost per call (~15
us) makes the update slower, at 128 it pays on one thread only. So the wide layers go to oneDNN
(``agent.onednn_min_width``, default 256: both dimensions of a layer's weight at least that wide) and every
other product stays where it was.

The two kernels round differently (the sums run in another order), so a run through oneDNN is not the same run
bit for bit as one through MKL; each is deterministic and gives the same bits on 1 and 2 threads
(tests/test_products.py). Only the update uses this: acting and evaluation keep torch's kernels, so evaluating a
checkpoint gives the same numbers either way. Under ``agent.precision=bfloat16`` autocast already sends the
products to oneDNN's bfloat16 kernels, and on CUDA there is no MKL: both keep torch's own.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Optional

import torch
from torch import Tensor, nn

__all__ = [
    "MatrixProducts",
    "TORCH_PRODUCTS",
    "describe",
    "linear_shapes",
    "onednn_unavailable_reason",
    "update_products",
]


def onednn_unavailable_reason(device: torch.device) -> Optional[str]:
    """Why oneDNN cannot take float32 products of tensors on ``device`` (one phrase), or None where it can."""
    if device.type != "cpu":
        return f"the networks are on {device.type}, and oneDNN multiplies CPU tensors only"
    if not torch.backends.mkldnn.is_available():
        return "this torch build has no oneDNN (torch.backends.mkldnn.is_available() is False)"
    try:
        # only whether the op exists: torch.ops resolves ops on attribute access
        getattr(torch.ops.mkldnn, "_linear_pointwise")  # noqa: B009
    except (AttributeError, RuntimeError):
        return "this torch build has no torch.ops.mkldnn._linear_pointwise"
    try:  # a build may register the op and still refuse it on this CPU: try one tiny product
        _onednn_linear(torch.ones(1, 2), torch.ones(2, 2), torch.zeros(2))
    except RuntimeError as e:
        return f"oneDNN refused a float32 product here ({str(e).splitlines()[0] if str(e) else type(e).__name__})"
    return None


def _onednn_linear(x: Tensor, weight: Tensor, bias: Optional[Tensor]) -> Tensor:
    """x W^T (+ b) through oneDNN's linear primitive with no fused post-op; the op is looked up at each call
    (torch.ops resolves ops on attribute access, and a build without it must still import this module)."""
    return torch.ops.mkldnn._linear_pointwise(x, weight, bias, "none", [], "")


class MatrixProducts:
    """The three products of a linear layer's passes, ``x W^T + b``, ``dz^T x`` and ``dz W``, through oneDNN where
    the layer's weight (out, in) is at least ``min_width`` wide in both dimensions, through torch's own
    ``addmm`` / ``mm`` otherwise (everywhere when ``min_width`` is None)."""

    __slots__ = ("min_width",)

    def __init__(self, min_width: Optional[int] = None) -> None:
        self.min_width = min_width

    def takes(self, out_features: int, in_features: int) -> bool:
        """Whether a layer with an (out, in) weight goes through oneDNN."""
        m = self.min_width
        return m is not None and out_features >= m and in_features >= m

    def linear(self, x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
        """x W^T + b, (B, in) -> (B, out)."""
        if self.takes(weight.shape[0], weight.shape[1]):
            return _onednn_linear(x, weight, bias)
        return torch.addmm(bias, x, weight.t())

    def weight_grad(self, dz: Tensor, x: Tensor) -> Tensor:
        """dL/dW = dz^T x, (B, out) and (B, in) -> (out, in)."""
        if self.takes(dz.shape[1], x.shape[1]):
            return _onednn_linear(dz.t(), x.t(), None)
        return dz.t().mm(x)

    def input_grad(self, dz: Tensor, weight: Tensor) -> Tensor:
        """dL/dx = dz W, (B, out) and (out, in) -> (B, in)."""
        if self.takes(weight.shape[0], weight.shape[1]):
            return _onednn_linear(dz, weight.t(), None)
        return dz.mm(weight)


TORCH_PRODUCTS = MatrixProducts(None)


def linear_shapes(*networks: nn.Module) -> list[tuple[int, int]]:
    """The (out, in) weight shape of every linear layer of ``networks``, in order."""
    return [
        (int(m.weight.shape[0]), int(m.weight.shape[1]))
        for net in networks
        for m in net.modules()
        if isinstance(m, nn.Linear)
    ]


def describe(
    min_width: Optional[int], products: MatrixProducts, weights: Sequence[tuple[int, int]], why_not: str
) -> Optional[str]:
    """The start line's account of the update's products, given every layer's (out, in) weight shape: None where
    no layer is wide enough for the option to matter."""
    wide = sum(products.takes(o, i) for o, i in weights)
    if wide:
        return (
            f"matrix products: oneDNN for {wide} of the update's {len(weights)} layers (those at least {min_width} "
            f"wide: agent.onednn_min_width), torch's own kernels for the rest"
        )
    if any(MatrixProducts(min_width).takes(o, i) for o, i in weights):
        return f"matrix products: torch's own kernels (agent.onednn_min_width={min_width}: {why_not})"
    return None


def update_products(min_width: Optional[int], device: torch.device, autocast: bool) -> MatrixProducts:
    """The products of ``DDPG.update``: oneDNN for the layers at least ``min_width`` wide where it can take them
    (float32 on the CPU), torch's own everywhere else (``min_width`` None, under autocast, on another device)."""
    if min_width is None or autocast or onednn_unavailable_reason(device) is not None:
        return TORCH_PRODUCTS
    return MatrixProducts(min_width)
