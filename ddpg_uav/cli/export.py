"""Export a policy: ``python -m ddpg_uav.cli.export [task=position] [export.run=DIR|FILE] [export.out_dir=DIR]``.

Writes, into ``outputs/export/<task>/<time>/`` (or ``export.out_dir``):

- ``policy.onnx``: the policy as an ONNX graph (``torch.onnx.export``, the dynamo exporter; needs the
  ``export`` extra: onnx, onnxscript, onnxruntime);
- ``policy.pt2``: the same as a ``torch.export`` program (``torch.export.load(path).module()``);
- ``policy.json``: what goes in and out: input names, order, units and normalisation, output units and
  bounds, the task's params, the source checkpoint and its SHA-256.

Both graphs take raw relative quantities and return the command in the env's units: for the position task
(D_T [m], delta_psi_T [rad], abs(N_a) [g]) -> N_a [g]; for the attitude task (delta_psi_c [rad]) -> N_a [g];
for the 3-D position task (D_T [m], delta_psi_T, delta_theta_T, theta [rad], N_a, N_v [g]) -> (N_a, N_v) [g]
(the endpoint one also takes delta_psi_c after the bearing); for ``task=gym`` the env's own observation -> its
action. The normalisation (D_T / d_max, angle / pi,
abs(N_a) / na_max, then the observation scaler) and the action scaling (tanh output u in [-1, 1] to
low + (u + 1)(high - low) / 2) are inside the graph; the batch size is dynamic; the weights are float32
whatever precision trained them. A policy trained with ``task.step_turn_obs`` takes the same raw inputs: the
graph computes the entries that option appends, clip(angle / (w dt), -1, 1), from them as the env does; with
``task.last_command_obs=false`` the last command's input is left out, as the env leaves it out.

Which policy: ``export.run`` (a run dir, its best.pt, else latest.pt, or a checkpoint file); without it the
newest run of the task under ``export.outputs_root``, else the policy shipped with the package, as for
``make eval``. The first line printed says which.
"""

from __future__ import annotations

import copy
import hashlib
import io
import json
import logging
import math
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, redirect_stdout
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Optional

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from ddpg_uav.cli.common import checkpoint_task, choose_checkpoint, explicit_override, fresh_dir, report_exits
from ddpg_uav.config import (
    ConfigError,
    ExportCommandConfig,
    ExportConfig,
    check_known_keys,
    register_configs,
)
from ddpg_uav.envs import VECTOR_ENVS
from ddpg_uav.envs.observation import turn_step_scale
from ddpg_uav.envs.params import (
    AttitudeParams,
    Endpoint3DParams,
    EndpointParams,
    InterceptParams,
    Position3DParams,
    PositionParams,
)
from ddpg_uav.envs.registry import task_name
from ddpg_uav.files import atomic_path, atomic_write
from ddpg_uav.policies import Policy, load_policy
from ddpg_uav.tasks import Task
from ddpg_uav.training.checkpoint import load_checkpoint
from ddpg_uav.training.layout import check_writable

ONNX_FILE, PROGRAM_FILE, SPEC_FILE = "policy.onnx", "policy.pt2", "policy.json"
INPUT_NAME = "observation"
EXTRA_MISSING = "the export needs the `export` extra (onnx, onnxscript, onnxruntime): pip install -e '.[export]'"


@dataclass(frozen=True)
class InputField:
    """One input of the exported graph: ``value / divisor`` is the env's observation component."""

    name: str
    symbol: str
    unit: str
    divisor: float


def input_fields(task: Task, obs_dim: int) -> list[InputField]:
    """The raw inputs of ``task``'s policy in order, with their units and the divisor the env normalises them by
    (the position observation D_T / d_max, delta_psi_T / pi, abs(N_a) / na_max; the attitude one
    delta_psi_c / pi; the endpoint one D_T / d_max, delta_psi_T / pi, delta_psi_c / pi, abs(N_a) / na_max; with
    ``signed_action_obs`` the signed N_a / na_max last; with ``last_command_obs=false`` no last command; a
    generic env's observation as it is). The entries ``step_turn_obs`` appends are no inputs: the graph derives
    them (:func:`turn_step_inputs`)."""
    fields = _eq_6_fields(task, obs_dim)
    dropped = VECTOR_ENVS[task.name].dropped_obs_index(task.params) if task.params is not None else None
    return fields if dropped is None else [f for i, f in enumerate(fields) if i != dropped]


def _climb_fields(p: Position3DParams) -> list[InputField]:
    """The 3-D tasks' inputs (``ddpg_uav.envs.position3d`` / ``endpoint3d``'s observation): each of the two
    commands just flown in g, as the planar tasks' last command is."""
    heading = [InputField("heading_error", "delta_psi_c = wrap(psi_T - psi_c) (eq. 9; > 0: turn left)", "rad", math.pi)]
    return [
        InputField("distance_to_target", "D_T, the 3-D distance", "m", float(p.d_max)),
        InputField("bearing_to_target", "delta_psi_T, horizontal (eq. 7; > 0: target to the left)", "rad", math.pi),
        *(heading if isinstance(p, Endpoint3DParams) else []),
        InputField(
            "elevation_to_target",
            "delta_theta_T = atan2(y_T - y, horizontal distance) - theta (> 0: target above the path)",
            "rad",
            math.pi,
        ),
        InputField("flight_path_angle", "theta", "rad", float(p.theta_max)),
        InputField("overload", "N_a = a_h na_max, the lateral command just flown (> 0: right turn)", "g", p.na_max),
        InputField("vertical_overload", "N_v = a_v nv_max, the vertical command just flown (cut)", "g", p.nv_max),
    ]


def _eq_6_fields(task: Task, obs_dim: int) -> list[InputField]:
    p = task.params
    if isinstance(p, Position3DParams):
        return _climb_fields(p)
    if isinstance(p, PositionParams):
        last_command = (
            InputField("overload", "N_a, the command just applied (> 0: right turn)", "g", float(p.na_max))
            if p.signed_action_obs
            else InputField("overload_magnitude", "abs(N_a)", "g", float(p.na_max))
        )
        if isinstance(p, InterceptParams):  # and TailEntryParams: ddpg_uav.envs.intercept's observation
            return [
                InputField("range", "R, the range to the target", "m", float(p.d_max)),
                InputField("bearing_to_target", "delta (eq. 7; > 0: target to the left)", "rad", math.pi),
                InputField("aspect", "A = wrap(lambda - psi_T) (0: dead astern of the target)", "rad", math.pi),
                InputField("closure_rate", "V_c = v cos(delta) - v_T cos(A)", "m/s", float(p.speed)),
                InputField("target_speed", "v_T", "m/s", float(p.speed)),
                last_command,
            ]
        if isinstance(p, EndpointParams):
            return [
                InputField("distance_to_target", "D_T", "m", float(p.d_max)),
                InputField("bearing_to_target", "delta_psi_T (eq. 7; > 0: target to the left)", "rad", math.pi),
                InputField(
                    "heading_error", "delta_psi_c = wrap(psi_T - psi_c) (eq. 9; > 0: turn left)", "rad", math.pi
                ),
                last_command,
            ]
        return [
            InputField("distance_to_target", "D_T", "m", float(p.d_max)),
            InputField("bearing_to_target", "delta_psi_T (eq. 7; > 0: target to the left)", "rad", math.pi),
            last_command,
        ]
    if isinstance(p, AttitudeParams):
        return [
            InputField("heading_error", "delta_psi_c = wrap(psi_T - psi_c) (eq. 9; > 0: turn left)", "rad", math.pi)
        ]
    return [InputField(f"obs_{i}", f"observation[{i}]", "as the env gives it", 1.0) for i in range(obs_dim)]


@dataclass(frozen=True)
class TurnStepInputs:
    """The observation entries ``task.step_turn_obs`` appends, derived from the normalised inputs as the env
    derives them: clip(x[i] * scale, -1, 1) for each i in ``indices`` (an angle / pi), scale = pi / (w dt)."""

    indices: tuple[int, ...]
    scale: float


def turn_step_inputs(task: Task) -> Optional[TurnStepInputs]:
    """What ``task``'s observation appends under ``step_turn_obs``; None where it appends nothing."""
    scale = turn_step_scale(task.params) if task.params is not None else 0.0
    return TurnStepInputs(tuple(VECTOR_ENVS[task.name].angle_obs_indices), scale) if scale else None


class ExportedPolicy(torch.nn.Module):
    """Raw inputs -> command in one graph: divide by each field's divisor, apply the observation scaler, run
    the actor (eval mode), map its [-1, 1] output to the env's action bounds, and multiply by ``output_gain``
    (the UAV envs take a in [-1, 1] and fly N_a = a na_max: gain na_max gives N_a in g; the 3-D tasks' gains
    [na_max, nv_max] give (N_a, N_v)), clipped to the bounds.
    With ``turn_steps`` the normalised inputs gain the entries ``step_turn_obs`` appends before the scaler."""

    inv_divisor: torch.Tensor
    offset: torch.Tensor
    scale: torch.Tensor
    low: torch.Tensor
    half_range: torch.Tensor
    gain: torch.Tensor
    out_low: torch.Tensor
    out_high: torch.Tensor
    turn_index: torch.Tensor
    turn_scale: torch.Tensor

    def __init__(
        self,
        policy: Policy,
        divisors: Sequence[float],
        output_gain: float | Sequence[float] = 1.0,
        turn_steps: Optional[TurnStepInputs] = None,
    ) -> None:
        super().__init__()
        self.actor = copy.deepcopy(policy.actor).float().cpu().eval()
        scaler = policy.observation_scaler
        low = torch.as_tensor(policy.action_low, dtype=torch.float32)
        high = torch.as_tensor(policy.action_high, dtype=torch.float32)
        self.register_buffer("inv_divisor", torch.tensor([1.0 / d for d in divisors], dtype=torch.float32))
        self.register_buffer("offset", torch.as_tensor(scaler.offset, dtype=torch.float32))
        self.register_buffer("scale", torch.as_tensor(scaler.scale, dtype=torch.float32))
        self.register_buffer("low", low)
        self.register_buffer("half_range", 0.5 * (high - low))
        gain = torch.tensor(output_gain, dtype=torch.float32)  # () or, one per action entry, (action_dim,)
        self.register_buffer("gain", gain)
        self.register_buffer("out_low", low * gain)
        self.register_buffer("out_high", high * gain)
        self.turn_steps = turn_steps
        if turn_steps is not None:
            self.register_buffer("turn_index", torch.tensor(turn_steps.indices, dtype=torch.long))
            self.register_buffer("turn_scale", torch.tensor(turn_steps.scale, dtype=torch.float32))

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        obs = observation * self.inv_divisor
        if self.turn_steps is not None:  # the env's float32 products, so the actor sees its very observation
            steps = torch.clamp(torch.index_select(obs, 1, self.turn_index) * self.turn_scale, -1.0, 1.0)
            obs = torch.cat([obs, steps], dim=1)
        normalized = (obs - self.offset) * self.scale
        command = (self.low + (self.actor(normalized) + 1.0) * self.half_range) * self.gain
        # float32 rounding can land one ulp outside the bounds; a flight computer gets them exactly
        return torch.minimum(torch.maximum(command, self.out_low), self.out_high)


def output_gain(task: Task) -> float | list[float]:
    """What the exported command is in: N_a [g] = env action * na_max for the UAV tasks, else the env action; the
    3-D tasks' two, [na_max, nv_max]: (N_a, N_v) [g] from (a_h, a_v)."""
    if isinstance(task.params, Position3DParams):
        return [float(task.params.na_max), float(task.params.nv_max)]
    return float(task.params.na_max) if task.params is not None else 1.0


def output_unit(task: Task) -> str:
    """policy.json's words for the exported command's unit."""
    if isinstance(task.params, Position3DParams):
        return (
            "g: (N_a, N_v), N_a = a_h na_max (> 0: right turn), N_v = a_v nv_max (> 0: the path pitches up), "
            "before the env's cut of a_v that keeps abs(theta) <= theta_max"
        )
    return "g (N_a of eq. 3; > 0: right turn)" if task.is_uav else "the env's action units"


def normalized_inputs(
    raw: np.ndarray, fields: Sequence[InputField], turn_steps: Optional[TurnStepInputs] = None
) -> np.ndarray:
    """The env observation the graph computes from raw inputs, with the graph's own float32 operations."""
    inv = np.array([1.0 / f.divisor for f in fields], dtype=np.float32)
    obs = np.asarray(raw, dtype=np.float32) * inv
    if turn_steps is None:
        return obs
    steps = np.clip(obs[:, list(turn_steps.indices)] * np.float32(turn_steps.scale), -1.0, 1.0)
    return np.concatenate([obs, steps], axis=1)


def raw_inputs(normalized_obs: np.ndarray, fields: Sequence[InputField]) -> np.ndarray:
    """The exported graph's input (float32) for env observations: each input's component times its divisor
    (the entries ``step_turn_obs`` appends, after the inputs' columns, are the graph's to derive)."""
    divisors = np.array([f.divisor for f in fields], dtype=np.float64)
    columns = np.asarray(normalized_obs, dtype=np.float64)[:, : len(fields)]
    return (columns * divisors).astype(np.float32)


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def policy_spec(task: Task, policy: Policy, fields: Sequence[InputField], checkpoint: Path) -> dict[str, Any]:
    """The content of policy.json."""
    uav = task.is_uav
    output = "overload" if uav else "action"
    turn_steps = turn_step_inputs(task)
    derived = (
        []
        if turn_steps is None
        else [
            {
                "from_index": i,
                "formula": "clip((observation[i] / divisor[i]) * scale, -1, 1): the angle in units of one "
                "decision's full-rate turn w dt (task.step_turn_obs), appended after the inputs",
                "scale": turn_steps.scale,
            }
            for i in turn_steps.indices
        ]
    )
    return {
        "format": "ddpg-uav exported policy, version 1",
        "task": task.name,
        "env_id": task.env_id,
        "files": {"onnx": ONNX_FILE, "torch_export": PROGRAM_FILE},
        "input": {
            "name": INPUT_NAME,
            "shape": ["batch", len(fields)],
            "dtype": "float32",
            "fields": [{"index": i, **asdict(f)} for i, f in enumerate(fields)],
            "derived": derived,
            "normalisation": "x = (concat(observation / divisor, derived) - offset) * scale, inside the graph",
            "offset": policy.observation_scaler.offset.tolist(),
            "scale": policy.observation_scaler.scale.tolist(),
        },
        "output": {
            "name": output,
            "shape": ["batch", int(policy.action_low.shape[0])],
            "dtype": "float32",
            "unit": output_unit(task),
            "low": (policy.action_low * np.asarray(output_gain(task))).tolist(),
            "high": (policy.action_high * np.asarray(output_gain(task))).tolist(),
            "mapping": "(low + (tanh output + 1) (high - low) / 2) * gain, clipped to [low, high], inside the graph",
            "gain": output_gain(task),
        },
        "task_params": asdict(task.params) if task.params is not None else dict(task.config.env_kwargs),
        "decision_period_s": task.dt,
        "source_checkpoint": str(checkpoint),
        "source_sha256": file_sha256(checkpoint),
        "trained_step": policy.meta.get("step"),
        "torch": torch.__version__,
    }


@contextmanager
def _quiet(*loggers: str) -> Iterator[None]:
    saved = [(logging.getLogger(n), logging.getLogger(n).level) for n in loggers]
    for logger, _ in saved:
        logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        for logger, level in saved:
            logger.setLevel(level)


def export_files(policy: Policy, task: Task, checkpoint: Path, out_dir: Path) -> list[Path]:
    """Write policy.onnx, policy.pt2 and policy.json into ``out_dir`` (each atomically); return their paths."""
    try:
        import onnxscript  # noqa: F401  (torch.onnx's dynamo exporter needs it)
    except ImportError:
        raise ConfigError(EXTRA_MISSING) from None
    fields = input_fields(task, policy.obs_dim)
    turn_steps = turn_step_inputs(task)
    width = len(fields) + (len(turn_steps.indices) if turn_steps is not None else 0)
    if width != policy.obs_dim:
        raise ConfigError(
            f"export: the policy takes {policy.obs_dim} observation entries, but task {task.name}'s params "
            f"give {width}: the checkpoint's task does not match its networks"
        )
    module = ExportedPolicy(policy, [f.divisor for f in fields], output_gain(task), turn_steps).eval()
    example = torch.zeros(2, len(fields), dtype=torch.float32)
    dynamic = ({0: torch.export.Dim("batch", min=1)},)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / ONNX_FILE, out_dir / PROGRAM_FILE, out_dir / SPEC_FILE]
    program = torch.export.export(module, (example,), dynamic_shapes=dynamic)
    with atomic_path(paths[1]) as tmp:
        torch.export.save(program, tmp)
    output = "overload" if task.is_uav else "action"
    with warnings.catch_warnings(), redirect_stdout(io.StringIO()), _quiet("torch.onnx", "onnxscript", "onnx_ir"):
        warnings.simplefilter("ignore")  # the exporter's progress lines and notes, none of them ours to act on
        onnx_program = torch.onnx.export(
            module,
            (example,),
            input_names=[INPUT_NAME],
            output_names=[output],
            dynamic_shapes=dynamic,
            dynamo=True,
            external_data=False,
            verbose=False,
        )
    assert onnx_program is not None
    with atomic_path(paths[0]) as tmp:
        onnx_program.save(str(tmp), external_data=False)
    atomic_write(paths[2], json.dumps(policy_spec(task, policy, fields, checkpoint), indent=2) + "\n")
    return paths


def export(ex: ExportConfig, task_name: str, task_given: Optional[str]) -> list[Path]:
    """Choose the policy as ``make eval`` does (``task_name``: whose newest run or shipped policy, unless
    ``ex.run``), export it, print what was written; ``task_given``: the task the command line asked for."""
    checkpoint, _, what = choose_checkpoint(ex.run, task_name, Path(ex.outputs_root))
    print(what.replace("evaluating", "exporting", 1), flush=True)
    task = Task.from_config(checkpoint_task(checkpoint, load_checkpoint(checkpoint), task_given))
    out_dir = Path(ex.out_dir) if ex.out_dir else fresh_dir(Path(ex.outputs_root) / "export" / task.name)
    policy = load_policy(checkpoint)
    check_writable(out_dir.resolve())  # a read-only or full dir: one line before the export's work
    paths = export_files(policy, task, checkpoint, out_dir.resolve())
    for path in paths:
        print(f"wrote {path}")
    return paths


@hydra.main(config_path="../../conf", config_name="export", version_base="1.3")
def _hydra_main(cfg: DictConfig) -> None:
    with report_exits("ddpg-uav-export"):
        check_known_keys(cfg, ExportCommandConfig, {"export": ExportConfig})
        ex = OmegaConf.to_object(cfg.export)  # the task node is only named: its interpolations need an agent
        assert isinstance(ex, ExportConfig)
        export(ex, task_name(cfg.task), explicit_override("task"))


def main() -> None:
    register_configs()
    _hydra_main()


if __name__ == "__main__":
    main()
