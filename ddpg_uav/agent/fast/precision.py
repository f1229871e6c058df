"""``agent.precision=bfloat16``: the update's matrix products under ``torch.autocast``, one context per gradient
computation, with float32 master weights, Adam state, targets and losses (``hyperparams.Precision``).

Why one context per computation and never one around a whole update: autocast keeps its bfloat16 copy of each
parameter until its context exits, so under one context the actor's step would see the critic's weights from
before the critic's step (tests/test_manual_grad.py). bfloat16 pays only where the products run natively
(CUDA, CPUs with AVX512-BF16 or AMX); elsewhere the agent warns (``SlowPrecisionWarning``).
"""

from __future__ import annotations

import contextlib
import warnings
from typing import Any, Optional

import torch

from ddpg_uav.agent.hyperparams import Precision
from ddpg_uav.errors import SlowPrecisionWarning

__all__ = ["autocast_dtype", "lowered", "native_bfloat16_missing"]


def native_bfloat16_missing(device: torch.device) -> Optional[str]:
    """Why bfloat16 products would be emulated on ``device`` (slower than float32), or None where they are native:
    CUDA devices that support bfloat16, CPUs that oneDNN runs bfloat16 on natively (AVX512-BF16 or AMX)."""
    if device.type == "cuda":
        return None if torch.cuda.is_bf16_supported() else f"{torch.cuda.get_device_name(device)} has no bfloat16"
    if device.type != "cpu":
        return None
    try:
        native = bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        native = False
    return None if native else "this CPU has no native bfloat16 matrix instructions (AVX512-BF16 or AMX)"


def autocast_dtype(precision: Precision | str, device: torch.device, stacklevel: int = 2) -> Optional[torch.dtype]:
    """The dtype the update's products are lowered to: None in float32, bfloat16 (with a ``SlowPrecisionWarning``
    pointing ``stacklevel`` frames up where this device would emulate it) under ``agent.precision=bfloat16``."""
    if Precision(precision) is not Precision.BFLOAT16:
        return None
    slow = native_bfloat16_missing(device)
    if slow is not None:
        warnings.warn(
            f"agent.precision=bfloat16 will be slower than float32 here: {slow}", SlowPrecisionWarning, stacklevel + 1
        )
    return torch.bfloat16


def lowered(device: torch.device, dtype: Optional[torch.dtype]) -> contextlib.AbstractContextManager[Any]:
    """The precision of one gradient computation: autocast to ``dtype``, or nothing where it is None."""
    if dtype is None:
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=dtype)
