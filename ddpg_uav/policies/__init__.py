"""The trained deterministic policy a = mu(s) (eq. 25) as a plain callable, and how to load one.

``load_policy("position")`` loads the policy shipped with the package; ``load_policy(path)`` loads a
checkpoint file or the best (else latest) checkpoint of a run directory. The result maps a batch of raw
env observations, shape (N, obs_dim), to env actions, shape (N, action_dim), deterministically. A policy
trained on an observation its task's params reshape (``task.step_turn_obs``, as ``make train TASK=position``
trains; ``task.last_command_obs=false``) also takes eq. (6)'s observation of the default env, shape
(N, eq6_width), and builds its own from it as the env would.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from omegaconf.errors import OmegaConfBaseException

from ddpg_uav.agent.networks import Actor
from ddpg_uav.agent.scaling import scale_action
from ddpg_uav.config import agent_config_from_plain, task_config_from_plain
from ddpg_uav.envs.observation import Eq6Adapter
from ddpg_uav.envs.registry import VECTOR_ENVS, task_params
from ddpg_uav.errors import ConfigError
from ddpg_uav.training.checkpoint import CheckpointError, check_compatible, load_checkpoint, one_line, restoring_from
from ddpg_uav.training.layout import is_group_dir

SHIPPED_DIR = Path(__file__).resolve().parent
SHIPPED_TASKS = ("position", "attitude", "endpoint", "intercept")


@dataclass(frozen=True)
class ObservationScaler:
    """Affine map of observations to [-1, 1] from finite Box bounds (the paper normalises states before the
    networks, section 3.2). The UAV envs already give normalised observations, and a Box with an infinite
    bound has no range to normalise by: both pass through unchanged (offset 0, scale 1)."""

    offset: np.ndarray
    scale: np.ndarray
    _identity: bool = field(init=False, repr=False, compare=False)

    @classmethod
    def for_space(cls, space: spaces.Box, already_normalized: bool) -> ObservationScaler:
        low = np.asarray(space.low, dtype=np.float64).reshape(-1)
        high = np.asarray(space.high, dtype=np.float64).reshape(-1)
        if already_normalized or not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            return cls(np.zeros_like(low, dtype=np.float32), np.ones_like(low, dtype=np.float32))
        half_range = np.where(high > low, (high - low) / 2.0, 1.0)
        return cls(((high + low) / 2.0).astype(np.float32), (1.0 / half_range).astype(np.float32))

    def __post_init__(self) -> None:
        # offset 0 and scale 1 (every UAV env): (x - 0) * 1 is x exactly in IEEE arithmetic (-0.0 and NaN
        # included; subnormals aside, which the envs cannot produce under train.flush_denormal), so __call__
        # just copies; it runs twice per training step.
        object.__setattr__(self, "_identity", not np.any(self.offset) and bool(np.all(self.scale == 1.0)))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self._identity:
            return np.array(obs, dtype=np.float32)
        return ((np.asarray(obs, dtype=np.float32) - self.offset) * self.scale).astype(np.float32, copy=False)

    def state(self) -> dict[str, list[float]]:
        return {"offset": self.offset.tolist(), "scale": self.scale.tolist()}

    @classmethod
    def from_state(cls, state: dict[str, list[float]]) -> ObservationScaler:
        return cls(np.asarray(state["offset"], dtype=np.float32), np.asarray(state["scale"], dtype=np.float32))


class Policy:
    """Deterministic policy a = mu(s) (eq. 25) on raw env observations, returning env actions. With
    ``from_eq6`` it also takes eq. (6)'s observation (``from_eq6.eq6_width`` entries) and reshapes it first."""

    def __init__(
        self,
        actor: torch.nn.Module,
        observation_scaler: ObservationScaler,
        action_low: np.ndarray,
        action_high: np.ndarray,
        meta: dict[str, Any] | None = None,
        from_eq6: Eq6Adapter | None = None,
    ) -> None:
        self.actor = actor
        self.observation_scaler = observation_scaler
        self.action_low = np.asarray(action_low, dtype=np.float32)
        self.action_high = np.asarray(action_high, dtype=np.float32)
        self.meta = dict(meta or {})
        self._device = next(actor.parameters()).device
        self.obs_dim = int(observation_scaler.offset.shape[0])
        # a width both layouts share would leave a batch's layout unknown: no reshaping then
        self.from_eq6 = from_eq6 if from_eq6 is not None and from_eq6.eq6_width != self.obs_dim else None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        if self.from_eq6 is not None and obs.ndim == 2 and obs.shape[1] == self.from_eq6.eq6_width:
            obs = self.from_eq6(obs)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            also = f" or eq. (6)'s (N, {self.from_eq6.eq6_width})" if self.from_eq6 is not None else ""
            raise ValueError(f"observations must have shape (N, {self.obs_dim}){also}, got {obs.shape}")
        was_training = self.actor.training  # the training loop evaluates its live actor: restore its mode
        self.actor.eval()
        try:
            with torch.inference_mode():
                normalized = torch.as_tensor(self.observation_scaler(obs), device=self._device)
                action = self.actor(normalized).cpu().numpy()
        finally:
            self.actor.train(was_training)
        return scale_action(action, self.action_low, self.action_high).astype(np.float32, copy=False)


def policy_payload(
    actor: torch.nn.Module,
    agent_config: dict[str, Any],
    observation_scaler: ObservationScaler,
    action_space: spaces.Box,
    task: dict[str, Any],
) -> dict[str, Any]:
    """The part of a checkpoint that :func:`load_policy` reads: the actor and what it needs around it."""
    return {
        "actor": {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()},
        # the signs a symmetric actor (agent.extras.symmetric_actor) mirrors with; None for a plain one
        "actor_mirror": actor.mirror() if isinstance(actor, Actor) else None,
        "agent_config": agent_config,
        "obs_dim": int(observation_scaler.offset.shape[0]),
        "action_dim": int(np.prod(action_space.shape)),
        "observation_scaler": observation_scaler.state(),
        "action_low": np.asarray(action_space.low, dtype=np.float64).reshape(-1).tolist(),
        "action_high": np.asarray(action_space.high, dtype=np.float64).reshape(-1).tolist(),
        "task": task,
    }


def resolve_checkpoint(task_or_path: str | Path) -> Path:
    """A shipped task name, a checkpoint file, or a run dir (its best, else latest, checkpoint) -> file."""
    if str(task_or_path) in SHIPPED_TASKS:
        return SHIPPED_DIR / f"{task_or_path}.pt"
    path = Path(task_or_path)
    if path.is_dir():
        for name in ("best.pt", "latest.pt"):
            candidate = path / "checkpoints" / name
            if candidate.is_file():
                return candidate
        if is_group_dir(path):  # seeds side by side: one run dir per member
            members = ", ".join(p.name for p in sorted(path.glob("seed_*")) if p.is_dir())
            raise CheckpointError(
                f"{path} holds seeds trained side by side: give one member's run dir, {path}/seed_<seed> ({members})"
            )
        raise CheckpointError(f"run dir {path} has no checkpoints/best.pt or checkpoints/latest.pt")
    if not path.exists():
        raise CheckpointError(
            f"{task_or_path!r} is neither a shipped task ({', '.join(SHIPPED_TASKS)}) nor an existing file or run dir"
        )
    return path


def load_policy(
    task_or_path: str | Path, device: str | torch.device = "cpu", expected_obs_dim: int | None = None
) -> Policy:
    """Load a deterministic policy: a shipped task name (``"position"``, ``"attitude"``, ``"endpoint"``,
    ``"intercept"``), a checkpoint file, or a run directory. Loading never runs code from the file
    (``weights_only=True``); a file whose actor does not fit the shape it declares, or (with ``expected_obs_dim``)
    another task's, is refused."""
    path = resolve_checkpoint(task_or_path)
    data = load_checkpoint(path, map_location=device)
    with restoring_from(path):  # a hand-edited file: a missing key or a wrong shape, in one line
        return _policy_from(data, path, device, expected_obs_dim)


def _policy_from(data: dict[str, Any], path: Path, device: str | torch.device, expected_obs_dim: int | None) -> Policy:
    payload = data.get("policy")
    if not isinstance(payload, dict):
        raise CheckpointError(f"checkpoint {path} has no policy section")
    config = agent_config_from_plain(payload["agent_config"])
    check_compatible(data, payload["obs_dim"], payload["action_dim"], config.hidden_sizes, source=path)
    if expected_obs_dim is not None and expected_obs_dim != payload["obs_dim"]:
        raise CheckpointError(
            f"{path} holds a policy for {payload['obs_dim']}-dim observations, not the {expected_obs_dim} asked for"
        )
    actor = Actor(
        payload["obs_dim"],
        payload["action_dim"],
        config.hidden_sizes,
        config.activation,
        config.batch_norm,
        config.final_layer_init,
        mirror=payload.get("actor_mirror"),  # absent from checkpoints older than the option: a plain actor
    ).to(device)
    try:
        actor.load_state_dict(payload["actor"])
    except RuntimeError as err:
        raise CheckpointError(
            f"checkpoint {path}: actor weights do not fit the network it describes: {one_line(err)}"
        ) from None
    scaler = ObservationScaler.from_state(payload["observation_scaler"])
    bounds = np.asarray(payload["action_low"]), np.asarray(payload["action_high"])
    widths = {
        "observation_scaler offset": (scaler.offset.shape, payload["obs_dim"]),
        "observation_scaler scale": (scaler.scale.shape, payload["obs_dim"]),
        "action_low": (bounds[0].shape, payload["action_dim"]),
        "action_high": (bounds[1].shape, payload["action_dim"]),
    }
    for name, (shape, width) in widths.items():
        if tuple(shape) != (int(width),):
            raise CheckpointError(f"checkpoint {path}: policy {name} has shape {tuple(shape)}, not ({width},)")
    meta = {"checkpoint": str(path), "task": payload.get("task", {}), "step": data.get("progress", {}).get("step")}
    return Policy(actor, scaler, bounds[0], bounds[1], meta, _eq6_adapter(meta["task"], path))


def _eq6_adapter(task: Any, path: Path) -> Eq6Adapter | None:
    """How the checkpoint's observation follows from eq. (6)'s; None for eq. (6)'s own and a generic env's."""
    name = task.get("name") if isinstance(task, dict) else None
    if name not in VECTOR_ENVS:
        return None
    try:
        params = task_params(task_config_from_plain(task))
    except (ValueError, ConfigError, OmegaConfBaseException) as err:  # say so, do not guess its layout
        raise CheckpointError(f"checkpoint {path}: its task section does not load: {err}") from None
    assert params is not None
    return VECTOR_ENVS[name].eq6_adapter(params)


def export_policy(checkpoint: str | Path, out: str | Path, command: str) -> Path:
    """Write the policy part of a training checkpoint (actor, scalers, task, config; no critic, optimizer or
    replay state) as a small checkpoint that :func:`load_policy` reads, with the command that trained it."""
    from ddpg_uav.training.checkpoint import save_checkpoint

    data = load_checkpoint(Path(checkpoint))
    payload: dict[str, Any] = {key: data[key] for key in ("policy", "config", "progress", "shape") if key in data}
    payload["provenance"] = {"trained_by": command, "source_checkpoint": str(checkpoint)}
    return save_checkpoint(payload, Path(out))
