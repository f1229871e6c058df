"""The config rules of a resume: which keys a resumed run may change, and how its config is formed.

What a checkpoint holds, and how a run continues from it bit for bit, is the trainer's business
(:meth:`ddpg_uav.training.loop.Trainer.state_dict`). Here: :func:`resume_config` forms the resumed run's config (the
saved one wins; only :data:`RESUMABLE_KEYS` may change), :func:`check_same_run` refuses a checkpoint of another
config, and :func:`prepare_argv` points Hydra at the run dir before it starts.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from enum import Enum
from pathlib import Path
from typing import Any, Optional

from omegaconf import DictConfig, ListConfig, OmegaConf

from ddpg_uav.config import (
    CONFIG_DIR,
    Config,
    TaskName,
    config_from_plain,
    grouped_config,
    integral_overrides,
    register_configs,
    renamed_overrides,
    validate,
)
from ddpg_uav.errors import CheckpointError, ConfigError
from ddpg_uav.training.checkpoint import load_checkpoint, restoring_from
from ddpg_uav.training.layout import (
    GROUP_MANIFEST,
    check_writable,
    create_unique_dir,
    is_group_dir,
    read_manifest,
    refuse_links,
)

# The keys a resume may change: they decide how long the run goes on and what the final evaluation does,
# never what the continued training computes. Everything else comes from the run's saved config.
RESUMABLE_KEYS = (
    "train.total_steps",
    "train.max_episodes",
    "train.stop_at_success",
    "train.stop_after_passes",
    "train.stop_at_time_ratio",
    "train.prefer_shorter_flights",
    "train.max_command_rate",
    "train.tie_scores_from",
    "train.progress",
    "train.torch_threads",
    "eval.episodes",
    "eval.num_envs",
    "eval.figure_episodes",
    "eval.figures",
)


def _flat(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict) and key != "env_kwargs":
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def changed_keys(saved: dict[str, Any], plain_cfg: dict[str, Any], ignore: Sequence[str] = ()) -> list[str]:
    """The dotted keys whose values differ between a run's saved config and a composed one (both plain), sorted;
    keys missing on one side (a config written before they existed, which took their defaults) and ``ignore``
    are not compared."""
    old, new = _flat(grouped_config(saved)), _flat(plain_cfg)
    return [key for key in sorted(set(old) & set(new)) if key not in ignore and old[key] != new[key]]


def check_same_run(saved: dict[str, Any], plain_cfg: dict[str, Any], path: Path) -> None:
    """A resume must use the saved config, except :data:`RESUMABLE_KEYS` (one-line ConfigError otherwise)."""
    changed = changed_keys(saved, plain_cfg, ignore=(*RESUMABLE_KEYS, "train.resume"))
    if changed:
        key = changed[0]
        old, new = _flat(grouped_config(saved))[key], _flat(plain_cfg)[key]
        raise ConfigError(
            f"train.resume: {key} is {old!r} in the run at {path}, got {new!r}; a resume "
            f"keeps the saved config except {', '.join(RESUMABLE_KEYS)}"
        )


def load_resume_checkpoint(resume: str) -> dict[str, Any]:
    """``<resume>/checkpoints/latest.pt``, loaded safely; refused (one line) if it holds no resume state or no
    config, or if it is a checkpoint of another task than the run dir's own record (``.hydra/config.yaml``)."""
    path = Path(resume) / "checkpoints" / "latest.pt"
    data = load_checkpoint(path)
    if "resume" not in data:
        raise CheckpointError(f"{path} holds no resume state (written before train.resume existed)")
    config = data.get("config")
    if not isinstance(config, dict):
        raise CheckpointError(f"checkpoint {path} does not load: it has no config section")
    data["config"] = config = grouped_config(config)  # a run saved before agent.extras: its flat keys, grouped
    for key in ("task", "agent", "train", "eval", "seed", "device"):
        if key not in config:
            raise CheckpointError(f"checkpoint {path} does not load: its config has no {key!r} entry")
    with restoring_from(path):
        saved_task = config["task"]
        recorded = _recorded_task(Path(resume))
        for key in ("name", "env_id"):
            if recorded is not None and key in recorded and _same_value(key, recorded[key], saved_task.get(key)):
                continue
            if recorded is not None and key in recorded:
                raise CheckpointError(
                    f"{path} is a checkpoint of task.{key}={saved_task.get(key)}, but {resume} is a run of "
                    f"task.{key}={recorded[key]} (its .hydra/config.yaml): a latest.pt copied from another run "
                    "is not resumed"
                )
    return data


def _same_value(key: str, recorded: Any, saved: Any) -> bool:
    """Whether a task key Hydra recorded equals the checkpoint's (Hydra writes the task name as its enum member
    name, ``ATTITUDE``; a checkpoint stores the value, ``attitude``)."""
    if key == "name":
        names = {str(recorded), str(saved)}
        return len({TaskName[n].value if n in TaskName.__members__ else n for n in names}) == 1
    return str(recorded) == str(saved)


def _recorded_task(run_dir: Path) -> Optional[dict[str, Any]]:
    """The task section Hydra recorded when the run dir was made (``.hydra/config.yaml``), or None if unknown."""
    try:
        loaded = OmegaConf.load(run_dir / ".hydra" / "config.yaml")
        task = loaded.get("task") if isinstance(loaded, DictConfig) else None
        plain = OmegaConf.to_container(task, resolve=False) if isinstance(task, DictConfig) else None
    except Exception:  # noqa: BLE001  (no file, or not Hydra's: nothing to compare with)
        return None
    return plain if isinstance(plain, dict) else None  # type: ignore[return-value]


def _override_key(override: str) -> tuple[str, str]:
    key, _, value = override.partition("=")
    return key.lstrip("+~"), value


def resume_config(composed: DictConfig, overrides: Sequence[str]) -> Config:
    """The config of ``train.resume=<run dir>``: the run's saved config (from its latest.pt), plus the command
    line's :data:`RESUMABLE_KEYS`. Any other override that changes a saved value is refused (one line), as is a
    ``task=`` naming another task; overrides equal to the saved values (``make train TASK=...``) pass."""
    run_dir = Path(str(composed.train.resume))
    saved = saved_run_config(run_dir)
    effective = copy.deepcopy(saved)
    for override in overrides:
        key, value = _override_key(override)
        if key.startswith("hydra") or key == "train.resume":  # hydra.run.dir, hydra/launcher=...
            continue
        if key == "task":
            if value != saved["task"]["name"]:
                raise ConfigError(
                    f"train.resume: {run_dir} is a run of task {saved['task']['name']}; task={value} cannot resume it"
                )
            continue
        if "." not in key and key not in ("seed", "device"):  # a group choice (experiment=paper): same as saved?
            saved_choice = _saved_choices(run_dir).get(key)
            if saved_choice is None or str(saved_choice) != value:
                raise ConfigError(
                    f"train.resume: {override} would replace part of the saved config of {run_dir} "
                    f"(it ran with {key}={saved_choice}); a resume accepts only the saved group "
                    f"choices and {', '.join(RESUMABLE_KEYS)}"
                )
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
            raise ConfigError(
                f"train.resume: {key} is {old!r} in the run at {run_dir}, got {new!r}; a resume keeps "
                f"the saved config except {', '.join(RESUMABLE_KEYS)}"
            )
        node[leaf] = new
    effective["train"]["resume"] = str(run_dir)
    return validate(config_from_plain(effective))


def saved_run_config(run_dir: Path) -> dict[str, Any]:
    """The plain config a run dir was trained with: a single run's (its latest.pt), or, for the parent dir of seeds
    trained side by side, the group's (``seed_group.json``)."""
    if is_group_dir(run_dir):
        return read_manifest(run_dir)["config"]
    return load_resume_checkpoint(str(run_dir))["config"]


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
    its ``.hydra/`` (the saved config stays the run's record). An old key takes its new name
    (:func:`~ddpg_uav.config.renamed_overrides`), and a whole number written as a float (``1e6``) for an integer
    key becomes that integer (:func:`~ddpg_uav.config.integral_overrides`). A fresh run's config is
    composed and checked first (:func:`~ddpg_uav.config.validate`), so a bad value leaves no directory behind,
    and its run dir (``hydra.run.dir``) is created here, exclusively: two runs started in the same second get a
    dir each (``<time>``, ``<time>_1``, ...). An explicit ``hydra.run.dir`` is the user's and is only checked
    writable.

    Raises :class:`ConfigError` / :class:`RunDirError` (one line) before any work.
    """
    if any(a.startswith("-") for a in argv[1:]):  # --help, --cfg, -m: Hydra's own modes, its keys only renamed
        return [argv[0], *renamed_overrides(argv[1:])]
    args = integral_overrides(renamed_overrides(argv[1:]))  # agent.n_steps=3, agent.buffer_size=1e6
    argv = [argv[0], *args]
    values = dict(_override_key(a) for a in args if "=" in a)
    resume = values.get("train.resume")
    run_dir = values.get("hydra.run.dir")
    if resume not in (None, "", "null", "None"):
        target = Path(resume.strip("'\""))
        if not (target / "checkpoints" / "latest.pt").is_file() and not is_group_dir(target):
            raise ConfigError(
                f"train.resume: {target} has no checkpoints/latest.pt and no {GROUP_MANIFEST} (is it a run directory?)"
            )
        if run_dir is not None and Path(run_dir.strip("'\"")).resolve() != target.resolve():
            raise ConfigError(f"train.resume continues {target} in place; drop hydra.run.dir={run_dir}")
        check_writable(target)
        refuse_links(target)
        extra = [f"hydra.run.dir={_quote(str(target))}"] if run_dir is None else []
        return [argv[0], *args, *extra, "hydra.output_subdir=null"]
    composed = _composed_run_config(args)
    if run_dir is not None and "${" not in run_dir:
        check_writable(Path(run_dir.strip("'\"")))
        return argv
    if run_dir is None and composed is not None:
        chosen = create_unique_dir(Path(str(composed.hydra.run.dir)))
        check_writable(chosen)
        return [argv[0], *args, f"hydra.run.dir={_quote(str(chosen))}"]
    if run_dir is None:
        root = values.get("eval.outputs_root", "outputs")
        if "${" not in root:
            check_writable(Path(root.strip("'\"")))
    return argv


def _composed_run_config(args: Sequence[str]) -> Optional[DictConfig]:
    """The config (with its ``hydra`` node) that Hydra will compose from ``args``, checked by
    :func:`~ddpg_uav.config.validate` (a :class:`ConfigError` propagates); None where composing or resolving it
    fails otherwise: Hydra then reports that itself, as it always has."""
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig

    register_configs()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            composed = compose(config_name="config", overrides=list(args), return_hydra_config=True)
            HydraConfig.instance().set_config(composed)
            str(composed.hydra.run.dir)  # resolvable now, or left to Hydra
    except Exception:  # noqa: BLE001  (Hydra's own message, from Hydra's own run, is the one to show)
        return None
    try:
        validate(composed)
    except ConfigError:
        raise
    except Exception:  # noqa: BLE001  (a failure validate does not name: the run reports it as before)
        return None
    return composed
