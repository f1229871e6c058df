"""Evaluate a trained policy: ``python -m ddpg_uav.cli.evaluate [task=position] [eval.run=DIR|FILE] [eval.*=...]``.

Runs ``eval.episodes`` test episodes with a = mu(s) (eq. 25, no noise) from seeds ``seed + eval.seed_offset``
(``seed``: as given, else the seed the checkpoint was trained with, so a run is tested on its own test starts)
and writes a new report (``metrics.json``, ``episodes.csv``, the paper-style figure ``trajectories.png``:
Fig. 8 or Fig. 9 layout, ``returns.png`` for ``task=gym``; and ``time_ratio.png``, the successful flights' time
over the optimum; no figure with ``eval.figures=false``) into ``<run>/evals/<time>/`` (a run's own
``eval/`` reports stay as training wrote them), ``outputs/eval/<task>/<time>/`` for a shipped policy, or
``eval.out_dir``. Without ``eval.run`` it takes the newest run of the task under ``eval.outputs_root``, else the
policy shipped with the package; the first line printed says which, and the report names it.

``eval.flight_model=jsbsim`` (``make jsbsim``) flies the same test starts on JSBSim's 6-DoF aircraft through
the autopilot of ``ddpg_uav.jsbsim`` and on the point mass: the report is the JSBSim flights', with the point
mass's headline beside it (``point_mass`` in metrics.json), altitude and speed deviations (``flight_quality``)
and ``flight_models.png`` (both tracks of the first episodes overlaid; with ``eval.figures``), in
``outputs/jsbsim/<task>/<time>/``.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from omegaconf import DictConfig

from ddpg_uav.cli.common import checkpoint_task, choose_checkpoint, explicit_override, fresh_dir, report_exits
from ddpg_uav.config import (
    ConfigError,
    EvalConfig,
    FlightModel,
    integral_overrides,
    register_configs,
    renamed_overrides,
    validate,
)
from ddpg_uav.envs.registry import task_name
from ddpg_uav.evaluation import plotting
from ddpg_uav.evaluation.acmi import write_acmi_files
from ddpg_uav.evaluation.episodes import EpisodeResults, PolicyFn, run_episodes, summarize
from ddpg_uav.evaluation.report import format_summary, report_label, time_to_goal_ratio, write_report
from ddpg_uav.evaluation.video import write_episode_videos
from ddpg_uav.policies import load_policy
from ddpg_uav.reference.climb_times import REFERENCE_FILE
from ddpg_uav.tasks import Task
from ddpg_uav.training.checkpoint import load_checkpoint
from ddpg_uav.training.layout import check_writable


def evaluation_seed(checkpoint: dict[str, Any], seed: int, seed_given: bool) -> int:
    """The ``seed`` whose test starts (``seed + eval.seed_offset``) an evaluation uses: the one given on the
    command line, else the seed the checkpoint was trained with, so that ``make eval RUN=<run>`` tests on the
    run's own test starts and reproduces its report."""
    if seed_given:
        return seed
    return int(checkpoint.get("config", {}).get("seed", seed))


WIND_KEYS = ("wind_speed", "wind_speed_max", "wind_direction", "turbulence")


def flight_conditions(task_cfg: Any, composed_task: Any) -> Any:
    """The checkpoint's task, flown in the air that the command line sets (``task.wind_speed=...``, the other
    wind keys and ``task.turbulence``): a policy is tested in conditions it was not trained for. Any other
    ``task.*`` key describes the policy's task and is the checkpoint's own."""
    given = {key: getattr(composed_task, key) for key in WIND_KEYS if explicit_override(f"task.{key}") is not None}
    if not given:
        return task_cfg
    if not hasattr(task_cfg, "wind_speed"):
        raise ConfigError(f"task.{next(iter(given))} is a UAV task key; task {task_name(task_cfg)} has no wind")
    return dataclasses.replace(task_cfg, **given)


def check_aircraft(task: Task, aircraft: str) -> None:
    """ConfigError (one line) unless JSBSim is installed and ``aircraft`` trims level at the task's speed and
    altitude."""
    from ddpg_uav.jsbsim.aircraft import INSTALL_HINT, JSBSimAircraft

    assert task.params is not None  # checked by the caller: a UAV task
    p = task.params
    try:
        JSBSimAircraft(aircraft).reset([p.speed, 0.0, 0.0, 0.5 * p.arena_x, p.flight_altitude, 0.5 * p.arena_z])
    except ImportError:
        raise ConfigError(f"eval.flight_model=jsbsim: {INSTALL_HINT}") from None
    except (ValueError, RuntimeError) as err:
        raise ConfigError(f"eval.aircraft={aircraft}: {err}") from None


def fly_on_jsbsim(
    policy: PolicyFn, task: Task, ev: EvalConfig, seed: int, point_mass: EpisodeResults
) -> tuple[EpisodeResults, dict[str, Any]]:
    """The point-mass test starts of ``point_mass`` flown on JSBSim (``ev.jsbsim_envs`` aircraft at a time, with
    progress on stdout); the results and the report keys they add: ``aircraft``, ``point_mass`` (its headline
    on the same starts) and ``flight_quality`` (altitude and speed deviations over the episodes)."""
    from ddpg_uav.jsbsim.aircraft import INSTALL_HINT  # the jsbsim wheel itself only when an aircraft is built
    from ddpg_uav.jsbsim.envs import JSBSIM_ENVS

    env_type = JSBSIM_ENVS[task.name]
    assert point_mass.start_states is not None and point_mass.targets is not None  # a UAV task records them
    started = time.perf_counter()

    def progress(done: int) -> None:
        rate = done / max(time.perf_counter() - started, 1e-9)
        print(f"jsbsim: {done}/{ev.episodes} episodes flown ({rate:.1f} per second)", flush=True)

    def make_env(n: int) -> Any:
        try:
            return env_type(n, task.params, aircraft=ev.aircraft)
        except ImportError:
            raise ConfigError(f"eval.flight_model=jsbsim: {INSTALL_HINT}") from None
        except ValueError as err:
            raise ConfigError(f"eval.aircraft={ev.aircraft}: {err}") from None

    try:
        results = run_episodes(
            policy,
            task,
            ev.episodes,
            seed,
            ev.jsbsim_envs,
            ev.figure_episodes,
            starts=(point_mass.start_states, point_mass.targets),
            make_env=make_env,
            on_chunk=progress,
        )
    except RuntimeError as err:  # a trim that fails, or JSBSim stopping a run
        raise ConfigError(f"eval.aircraft={ev.aircraft}: {err}") from None
    reference = summarize(point_mass, time_to_goal_ratio(task, point_mass))
    quality = results.flight_quality or {}
    return results, {
        "aircraft": ev.aircraft,
        "point_mass": {
            key: reference.get(key)
            for key in ("success_rate", "success_ci95", "mean_steps_to_success", "time_ratio_mean", "command_rate_mean")
        },
        "flight_quality": {
            "altitude_error_mean_m": float(quality["altitude_error_mean"].mean()),
            "altitude_error_max_m": float(quality["altitude_error_max"].max()),
            "altitude_error_max_p95_m": float(np.percentile(quality["altitude_error_max"], 95)),
            "speed_error_mean_mps": float(quality["speed_error_mean"].mean()),
            "speed_error_max_mps": float(quality["speed_error_max"].max()),
            "speed_error_max_p95_mps": float(np.percentile(quality["speed_error_max"], 95)),
        },
    }


def report_dir(ev: EvalConfig, checkpoint_path: Path, task: str) -> Path:
    """Where the report goes (``eval.out_dir``, else a new dir), resolved and checked writable now, not after
    every episode is flown."""
    if ev.out_dir is not None:
        out_dir = Path(ev.out_dir)
    elif ev.flight_model is FlightModel.JSBSIM:
        out_dir = fresh_dir(Path(ev.outputs_root) / "jsbsim" / task)
    elif checkpoint_path.parent.name == "checkpoints":  # beside the run's own reports, never over them
        out_dir = fresh_dir(checkpoint_path.parent.parent / "evals")
    else:  # a shipped policy or a loose file: never write into the package
        out_dir = fresh_dir(Path(ev.outputs_root) / "eval" / task)
    out_dir = out_dir.resolve()  # printed and recorded as a path that works from anywhere
    check_writable(out_dir)
    return out_dir


def check_outputs(ev: EvalConfig, task: Task) -> None:
    """ConfigError (one line) for an output the task cannot give: a replay, a video or JSBSim without an aircraft
    (``task=gym``), JSBSim for a task it has no env for. The 3-D tasks' videos draw the plan view over the side
    view (``ddpg_uav.envs.render.ClimbRenderer``)."""
    on_jsbsim = ev.flight_model is FlightModel.JSBSIM
    for key, wanted in (("acmi", ev.acmi), ("video", ev.video), ("flight_model=jsbsim", on_jsbsim)):
        if wanted and task.params is None:
            shown = key if "=" in key else f"{key}=true"
            raise ConfigError(f"eval.{shown} needs a UAV task (it flies an aircraft); task {task.name} has none")
    if on_jsbsim:
        from ddpg_uav.jsbsim.envs import JSBSIM_ENVS  # the jsbsim wheel itself only when an aircraft is built

        if task.name not in JSBSIM_ENVS:
            raise ConfigError(
                f"eval.flight_model=jsbsim flies the tasks {', '.join(JSBSIM_ENVS)}; task {task.name} has no JSBSim env"
            )


def reference_file(checkpoint_path: Path, out_dir: Path) -> Path:
    """Where the 3-D tasks' reference times are kept: the run dir's file (``climb_times.REFERENCE_FILE``, its
    training's test starts already solved) for a checkpoint of a run, else the report's own."""
    in_run = checkpoint_path.parent.name == "checkpoints"
    return (checkpoint_path.parent.parent if in_run else out_dir) / REFERENCE_FILE


def evaluate(cfg: DictConfig) -> dict[str, Any]:
    """Test the chosen policy (module docstring) and write its report; returns its metrics."""
    typed = validate(cfg)
    ev = typed.eval
    checkpoint_path, kind, what = choose_checkpoint(ev.run, task_name(typed.task), Path(ev.outputs_root))
    print(what, flush=True)
    checkpoint = load_checkpoint(checkpoint_path)
    task_cfg = flight_conditions(checkpoint_task(checkpoint_path, checkpoint, explicit_override("task")), typed.task)
    task = Task.from_config(task_cfg)
    on_jsbsim = ev.flight_model is FlightModel.JSBSIM
    check_outputs(ev, task)
    if on_jsbsim:  # JSBSim's atmosphere is still: so is the point-mass reference, whatever the policy trained in
        if any(explicit_override(f"task.{key}") is not None for key in WIND_KEYS):
            raise ConfigError(
                "eval.flight_model=jsbsim flies in still air: drop the task.wind_* / task.turbulence keys"
            )
        still = {"wind_speed": 0.0, "wind_speed_max": None, "wind_direction": None, "turbulence": "none"}
        task_cfg = dataclasses.replace(task_cfg, **still)
    policy: PolicyFn = load_policy(checkpoint_path)
    out_dir = report_dir(ev, checkpoint_path, task_name(task_cfg))
    task = Task.from_config(task_cfg, reference_file=reference_file(checkpoint_path, out_dir))  # in the air flown
    seed = evaluation_seed(checkpoint, typed.seed, explicit_override("seed") is not None) + ev.seed_offset
    started = time.perf_counter()
    if on_jsbsim:
        check_aircraft(task, ev.aircraft)  # a model that cannot fly the task fails now, not after the point mass
    results = run_episodes(policy, task, ev.episodes, seed, ev.num_envs, ev.figure_episodes)
    flown: dict[str, Any] = {}
    if on_jsbsim:
        point_mass = results
        results, flown = fly_on_jsbsim(policy, task, ev, seed, point_mass)
    extra = {
        **report_label(checkpoint_path, kind),
        "seed": seed,
        "shipped": kind == "shipped",
        "flight_model": ev.flight_model.value,
        **flown,
        "wall_time_s": time.perf_counter() - started,
    }
    metrics, paths = write_report(out_dir, task, results, extra, figures=ev.figures)
    if on_jsbsim and ev.figures:
        fig = plotting.flight_model_figure(
            task.name, task.params, results.trajectories, point_mass.trajectories, f"JSBSim {ev.aircraft}"
        )
        paths.append(plotting.save_figure(fig, out_dir / "flight_models.png"))
    elif on_jsbsim:  # none drawn: nor one left from another report in eval.out_dir
        (out_dir / "flight_models.png").unlink(missing_ok=True)
    if ev.acmi:
        label = f"{metrics['policy']} policy {checkpoint_path.name}"
        paths = [*paths, *write_acmi_files(out_dir, results.trajectories, task.name, task.params, label)]
    if ev.video:
        paths = [*paths, *write_episode_videos(out_dir, results.trajectories, task.name, task.params, ev.video_every)]
    print(format_summary(metrics))
    for path in paths:
        print(f"wrote {path}")
    return metrics


@hydra.main(config_path="../../conf", config_name="evaluate", version_base="1.3")
def _hydra_main(cfg: DictConfig) -> None:
    with report_exits("ddpg-uav-eval"):
        evaluate(cfg)


def main() -> None:
    register_configs()
    sys.argv = [sys.argv[0], *integral_overrides(renamed_overrides(sys.argv[1:]))]  # eval.episodes=1e3
    _hydra_main()


if __name__ == "__main__":
    main()
