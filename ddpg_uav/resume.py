"""Resuming a run exactly: what a checkpoint must hold besides the networks, and how a resume's config is formed.

:func:`capture_state` / :func:`restore_state` turn the training loop's state (replay buffer, noise and RNG
states, the envs' aircraft, counters, rolling metrics) into tensors and plain data and back, so that
``train.resume=<run dir>`` continues from ``checkpoints/latest.pt`` with, on CPU, the same final weights bit for
bit as an uninterrupted run. :func:`resume_config` forms the resumed run's config (the saved one wins; only
:data:`RESUMABLE_KEYS` may change) and :func:`prepare_argv` points Hydra at the run dir before it starts.
"""

from __future__ import annotations

import copy
import warnings
from collections import deque
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import torch
from omegaconf import DictConfig, ListConfig, OmegaConf

from ddpg_uav.agent.buffer import ReplayBuffer
from ddpg_uav.agent.ddpg import DDPG, UpdateMetrics
from ddpg_uav.checkpoint import CheckpointError, check_writable, load_checkpoint
from ddpg_uav.config import Config, ConfigError, EvalConfig, TrainConfig, task_config_from_plain, validate
from ddpg_uav.policy import agent_config_from_plain

# The keys a resume may change: they decide how long the run goes on and what the final evaluation does,
# never what the continued training computes. Everything else comes from the run's saved config.
RESUMABLE_KEYS = ("train.total_steps", "train.max_episodes", "train.stop_at_success", "train.progress",
                  "train.torch_threads", "eval.episodes", "eval.num_envs", "eval.figure_episodes")


class ResumeNotExactWarning(UserWarning):
    """A resumed run will not match an uninterrupted one (no replay buffer saved, or a generic gym env)."""


@dataclass
class LoopState:
    """The training loop's own variables: what a checkpoint needs, besides the agent, buffer, noise and envs."""

    obs: np.ndarray
    episode_return: np.ndarray
    episode_length: np.ndarray
    recent_success: deque[bool]
    recent_returns: list[float]
    recent_lengths: list[int]
    exploration: np.ndarray
    metrics: Optional[UpdateMetrics]
    step: int
    episodes: int
    next_log: int
    next_eval: int
    next_ckpt: int
    best_score: Optional[float]


def _flat(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict) and key != "env_kwargs":
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def capture_state(state: LoopState, agent: DDPG, buffer: ReplayBuffer, noise: Any,
                    warmup_rng: np.random.Generator, envs: Any, save_buffer: bool) -> dict[str, Any]:
    """Everything :func:`train` restores on resume, as tensors and plain data (``weights_only`` loadable)."""
    env = envs.unwrapped
    noise_state = getattr(noise, "state", None)  # OU has a state; Gaussian noise has none
    return {
        "buffer": buffer.state_dict() if save_buffer else None,
        "noise_state": torch.from_numpy(np.array(noise_state)) if noise_state is not None else None,
        "noise_rng": copy.deepcopy(noise.rng.bit_generator.state),
        "warmup_rng": copy.deepcopy(warmup_rng.bit_generator.state),
        "torch_rng": torch.get_rng_state(),
        "env": env.get_state() if hasattr(env, "get_state") else None,
        "obs": torch.from_numpy(np.array(state.obs)),
        "episode_return": torch.from_numpy(state.episode_return.copy()),
        "episode_length": torch.from_numpy(state.episode_length.copy()),
        "recent_success": [bool(x) for x in state.recent_success],
        "recent_returns": [float(x) for x in state.recent_returns],
        "recent_lengths": [int(x) for x in state.recent_lengths],
        "exploration": torch.from_numpy(np.array(state.exploration, dtype=np.float64)),
        "metrics": None if state.metrics is None else {k: v.detach().cpu() for k, v in state.metrics._asdict().items()},
        "next_log": state.next_log, "next_eval": state.next_eval, "next_ckpt": state.next_ckpt,
    }


def restore_state(data: dict[str, Any], agent: DDPG, buffer: ReplayBuffer, noise: Any, warmup_rng: np.random.Generator,
             envs: Any, tc: TrainConfig, device: torch.device, env_seed: int) -> LoopState:
    """Put a latest.pt back into the freshly built objects; returns the loop's variables."""
    saved, progress = data["resume"], data["progress"]
    agent.load_state_dict(data["agent"])
    if saved["buffer"] is not None:
        buffer.load_state_dict(saved["buffer"])
    else:
        warnings.warn("the checkpoint holds no replay buffer (train.save_buffer=false): the resumed run starts "
                      "with an empty buffer and will not match an uninterrupted run", ResumeNotExactWarning,
                      stacklevel=3)
    if saved["noise_state"] is not None:
        noise.state[...] = saved["noise_state"].numpy()
    noise.rng.bit_generator.state = saved["noise_rng"]
    warmup_rng.bit_generator.state = saved["warmup_rng"]
    torch.set_rng_state(saved["torch_rng"])
    step = int(progress["step"])
    state = LoopState(
        obs=saved["obs"].numpy().copy(),
        episode_return=saved["episode_return"].numpy().copy(),
        episode_length=saved["episode_length"].numpy().copy(),
        recent_success=deque(saved["recent_success"], maxlen=tc.success_window),
        recent_returns=list(saved["recent_returns"]),
        recent_lengths=list(saved["recent_lengths"]),
        exploration=saved["exploration"].numpy().copy(),
        metrics=None if saved["metrics"] is None else UpdateMetrics(**{k: v.to(device)
                                                                        for k, v in saved["metrics"].items()}),
        step=step, episodes=int(progress["episode"]),
        next_log=int(saved["next_log"]), next_eval=int(saved["next_eval"]), next_ckpt=int(saved["next_ckpt"]),
        best_score=progress["best_eval_score"],
    )
    env = envs.unwrapped
    if saved["env"] is not None and hasattr(env, "set_state"):
        env.set_state(saved["env"])
    else:  # a generic Gymnasium env: its internals are not plain data, so every env restarts its episode
        warnings.warn("task=gym: the env's internal state cannot be saved, so every env restarts its episode "
                      "and the resumed run will not match an uninterrupted run", ResumeNotExactWarning, stacklevel=3)
        reseed = int(np.random.SeedSequence([env_seed, step]).generate_state(1)[0])
        state.obs, _ = envs.reset(seed=reseed)
        state.episode_return[:] = 0.0
        state.episode_length[:] = 0
        noise.reset()
    return state


def check_same_run(saved: dict[str, Any], plain_cfg: dict[str, Any], path: Path) -> None:
    """A resume must use the saved config, except :data:`RESUMABLE_KEYS` (one-line ConfigError otherwise)."""
    old, new = _flat(saved), _flat(plain_cfg)
    for key in sorted(set(old) | set(new)):
        if key in RESUMABLE_KEYS or key == "train.resume" or key not in old or key not in new:
            continue  # keys missing on one side: a config written before they existed
        if old[key] != new[key]:
            raise ConfigError(f"train.resume: {key} is {old[key]!r} in the run at {path}, got {new[key]!r}; a resume "
                              f"keeps the saved config except {', '.join(RESUMABLE_KEYS)}")


def load_resume_checkpoint(resume: str) -> dict[str, Any]:
    """``<resume>/checkpoints/latest.pt``, loaded safely; refused (one line) if it holds no resume state."""
    path = Path(resume) / "checkpoints" / "latest.pt"
    data = load_checkpoint(path)
    if "resume" not in data:
        raise CheckpointError(f"{path} holds no resume state (written before train.resume existed)")
    return data


def config_from_plain(plain: dict[str, Any]) -> Config:
    """The typed config a checkpoint's plain ``"config"`` describes (keys added since it was written get defaults)."""
    try:
        return Config(
            task=task_config_from_plain(plain["task"]),
            agent=agent_config_from_plain(plain["agent"]),
            train=OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(TrainConfig), plain["train"])),
            eval=OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(EvalConfig), plain["eval"])),
            seed=int(plain["seed"]),
            device=str(plain["device"]),
        )
    except (KeyError, ValueError, TypeError) as err:  # omegaconf's errors are ValueErrors
        message = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"the checkpoint's config cannot be read: {message}") from None


def _override_key(override: str) -> tuple[str, str]:
    key, _, value = override.partition("=")
    return key.lstrip("+~"), value


def resume_config(composed: DictConfig, overrides: Sequence[str]) -> Config:
    """The config of ``train.resume=<run dir>``: the run's saved config (from its latest.pt), plus the command
    line's :data:`RESUMABLE_KEYS`. Any other override that changes a saved value is refused (one line), as is a
    ``task=`` naming another task; overrides equal to the saved values (``make train TASK=...``) pass."""
    run_dir = Path(str(composed.train.resume))
    data = load_checkpoint(run_dir / "checkpoints" / "latest.pt")
    saved = data["config"]
    effective = copy.deepcopy(saved)
    for override in overrides:
        key, value = _override_key(override)
        if key.startswith("hydra") or key == "train.resume":  # hydra.run.dir, hydra/launcher=...
            continue
        if key == "task":
            if value != saved["task"]["name"]:
                raise ConfigError(f"train.resume: {run_dir} is a run of task {saved['task']['name']}; task={value} "
                                  f"cannot resume it")
            continue
        if "." not in key and key not in ("seed", "device"):  # a group choice (experiment=paper): same as saved?
            saved_choice = _saved_choices(run_dir).get(key)
            if saved_choice is None or str(saved_choice) != value:
                raise ConfigError(f"train.resume: {override} would replace part of the saved config of {run_dir} "
                                  f"(it ran with {key}={saved_choice}); a resume accepts only the saved group "
                                  f"choices and {', '.join(RESUMABLE_KEYS)}")
            continue
        new = _plain_value(OmegaConf.select(composed, key))
        group, _, leaf = key.rpartition(".")
        node: Any = effective
        for part in group.split(".") if group else []:
            node = node.get(part, {}) if isinstance(node, dict) else {}
        old = node.get(leaf) if isinstance(node, dict) else None
        if new == old:
            continue
        if key not in RESUMABLE_KEYS:
            raise ConfigError(f"train.resume: {key} is {old!r} in the run at {run_dir}, got {new!r}; a resume keeps "
                              f"the saved config except {', '.join(RESUMABLE_KEYS)}")
        node[leaf] = new
    effective["train"]["resume"] = str(run_dir)
    return validate(config_from_plain(effective))


def _saved_choices(run_dir: Path) -> dict[str, Any]:
    """The config-group choices the run was composed with (Hydra's ``.hydra/hydra.yaml``), or {} if unknown."""
    try:
        choices = OmegaConf.load(run_dir / ".hydra" / "hydra.yaml").hydra.runtime.choices
        return dict(OmegaConf.to_container(choices, resolve=False))  # type: ignore[arg-type]
    except Exception:  # noqa: BLE001  (no file, or not Hydra's: the choices are unknown)
        return {}


def _plain_value(value: Any) -> Any:
    """A composed config value as the plain data a checkpoint stores (containers as dicts/lists, enums as values)."""
    if isinstance(value, (DictConfig, ListConfig)):
        value = OmegaConf.to_container(value, resolve=True)
    if isinstance(value, dict):
        return {k: _plain_value(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain_value(v) for v in value]
    return value.value if isinstance(value, Enum) else value


def _quote(path: str) -> str:
    safe = all(c.isalnum() or c in "_./-:" for c in path)
    return path if safe else "'" + path.replace("\\", "\\\\").replace("'", "\\'") + "'"


def prepare_argv(argv: list[str]) -> list[str]:
    """Before Hydra runs: ``train.resume=<dir>`` makes Hydra's run dir that dir, and stops Hydra from rewriting
    its ``.hydra/`` (the saved config stays the run's record); a fresh run's output dir is checked writable.

    Raises :class:`ConfigError` / :class:`RunDirError` (one line) before any work.
    """
    args = argv[1:]
    if any(a.startswith("-") for a in args):  # --help, --cfg, -m: leave Hydra's own modes alone
        return argv
    values = dict(_override_key(a) for a in args if "=" in a)
    resume = values.get("train.resume")
    run_dir = values.get("hydra.run.dir")
    if resume not in (None, "", "null", "None"):
        target = Path(resume.strip("'\""))
        if not (target / "checkpoints" / "latest.pt").is_file():
            raise ConfigError(f"train.resume: {target} has no checkpoints/latest.pt (is it a run directory?)")
        if run_dir is not None and Path(run_dir.strip("'\"")).resolve() != target.resolve():
            raise ConfigError(f"train.resume continues {target} in place; drop hydra.run.dir={run_dir}")
        check_writable(target)
        extra = [f"hydra.run.dir={_quote(str(target))}"] if run_dir is None else []
        return [argv[0], *args, *extra, "hydra.output_subdir=null"]
    if run_dir is not None and "${" not in run_dir:
        check_writable(Path(run_dir.strip("'\"")))
    elif run_dir is None:
        root = values.get("eval.outputs_root", "outputs")
        if "${" not in root:
            check_writable(Path(root.strip("'\"")))
    return argv
