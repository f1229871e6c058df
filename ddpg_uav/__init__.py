"""DDPG for UAV maneuvering decisions under endpoint constraints (EUCASS 2019-419), from scratch in PyTorch.

``import ddpg_uav`` registers the Gymnasium ids ``UAVPosition-v0`` and ``UAVAttitude-v0``;
``ddpg_uav.load_policy("position")`` loads a trained policy (imported lazily: env users need no torch).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ddpg_uav.envs import register_envs

__version__ = "0.1.0"
__all__ = ["load_policy", "register_envs", "__version__"]

register_envs()

if TYPE_CHECKING:
    from ddpg_uav.policies import load_policy


def __getattr__(name: str) -> Any:
    if name == "load_policy":
        from ddpg_uav.policies import load_policy

        return load_policy
    raise AttributeError(f"module 'ddpg_uav' has no attribute {name!r}")
