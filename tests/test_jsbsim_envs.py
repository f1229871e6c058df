"""The point-mass tasks on JSBSim (ddpg_uav/jsbsim/envs.py) and ``make jsbsim``'s evaluation: same rules and
starts as the point mass, only each aircraft's first episode flown, still air only, the report's extra keys."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("jsbsim")

from hydra import compose, initialize_config_dir  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import open_dict  # noqa: E402

from ddpg_uav.cli.evaluate import check_aircraft, evaluate  # noqa: E402
from ddpg_uav.config import CONFIG_DIR, ConfigError, PositionTaskConfig, register_configs  # noqa: E402
from ddpg_uav.envs import PositionVectorEnv  # noqa: E402
from ddpg_uav.evaluation.episodes import run_episodes, summarize  # noqa: E402
from ddpg_uav.evaluation.report import time_to_goal_ratio  # noqa: E402
from ddpg_uav.jsbsim.envs import JSBSimAttitudeEnv, JSBSimPositionEnv  # noqa: E402
from ddpg_uav.policies import SHIPPED_DIR, load_policy  # noqa: E402
from ddpg_uav.tasks import Task  # noqa: E402

START = [200.0, 0.0, 0.3, 21_000.0, 2500.0, 23_000.0]  # 4.5 km south-west of the target, heading a little left


def test_the_jsbsim_env_starts_where_the_point_mass_does_and_flies_alike_straight_ahead() -> None:
    on_jsbsim, point_mass = JSBSimPositionEnv(1), PositionVectorEnv(1)
    a, info_a = on_jsbsim.reset(seed=0, options={"state": START})
    b, info_b = point_mass.reset(seed=0, options={"state": START})
    np.testing.assert_allclose(a, b, atol=1e-4)  # the trimmed track is a hair off the requested one
    np.testing.assert_allclose(info_a["state"][0][[3, 5]], [21_000.0, 23_000.0], atol=1e-6)
    assert info_a["state"][0][2] == pytest.approx(0.3, abs=1e-4)  # the trimmed track: within 0.006 deg
    for _ in range(30):  # 3 s straight
        a, *_ = on_jsbsim.step(np.zeros((1, 1)))
        b, *_ = point_mass.step(np.zeros((1, 1)))
    np.testing.assert_allclose(a, b, atol=2e-3)  # distance to within 20 m, bearing within 0.4 deg
    on_jsbsim.close()


def test_a_right_command_turns_right_at_the_point_mass_rate() -> None:
    env = JSBSimPositionEnv(1)
    env.reset(seed=0, options={"state": START})
    for _ in range(100):  # 10 s of N_a = +4
        env.step(np.ones((1, 1)))
    turned = env._state[2, 0] - START[2]
    assert -np.radians(11.24) * 10 < turned < -np.radians(11.24) * 10 * 0.8  # right: psi_c falls; the roll-in lags
    assert env.deviations["altitude_error_max"][0] < 20.0


def test_only_each_aircrafts_first_episode_is_flown() -> None:
    env = JSBSimPositionEnv(1)
    close = [200.0, 0.0, 0.0, 24_300.0, 2500.0, 25_000.0]  # 700 m south, pointing at the target: in the ring in ~1 s
    env.reset(seed=0, options={"state": close})
    steps = 0
    while True:
        steps += 1
        _, _, terminated, truncated, info = env.step(np.zeros((1, 1)))
        if terminated[0] or truncated[0]:
            break
    assert terminated[0] and info["success"][0] and steps < 15
    parked = env._state.copy()
    for _ in range(5):
        env.step(np.ones((1, 1)))
    np.testing.assert_array_equal(env._state, parked)  # the next episode's start, not flown
    assert env._decisions[0] == steps


def test_wind_turbulence_and_state_capture_are_refused() -> None:
    with pytest.raises(ValueError, match="the JSBSim flights are in still air"):
        JSBSimAttitudeEnv(1, params={"turbulence": "light"})
    env = JSBSimAttitudeEnv(1)
    with pytest.raises(NotImplementedError, match="cannot be saved"):
        env.get_state()


def test_run_episodes_flies_the_given_starts_whatever_the_seed_and_chunking() -> None:
    task = Task.from_config(PositionTaskConfig())
    policy = load_policy("position")
    whole = run_episodes(policy, task, 12, 7, num_envs=12, record=0)
    assert whole.start_states is not None and whole.targets is not None
    given = (whole.start_states, whole.targets)
    again = run_episodes(policy, task, 12, 99, num_envs=12, record=0, starts=given)  # another seed: same starts
    np.testing.assert_array_equal(again.returns, whole.returns)
    chunked = run_episodes(policy, task, 12, 99, num_envs=5, record=0, starts=given)
    # the same starts in chunks of 5 (the policy's batch of 5 may round differently from 12: compare the starts)
    np.testing.assert_array_equal(chunked.start_states, whole.start_states)
    np.testing.assert_array_equal(chunked.targets, whole.targets)
    with pytest.raises(ValueError, match="starts must hold 12 start states"):
        run_episodes(policy, task, 12, 7, starts=(whole.start_states[:3], whole.targets[:3]))


def _evaluate(*overrides: str) -> dict:
    """``python -m ddpg_uav.cli.evaluate <overrides>`` in this process (the Hydra config and overrides it would see)."""
    register_configs()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=list(overrides), return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg["hydra"]
    return evaluate(cfg)


def test_evaluate_on_jsbsim_reports_both_flight_models_on_the_same_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "jsb"
    budget = ["eval.episodes=3", "eval.num_envs=3", "eval.jsbsim_envs=2", "eval.figure_episodes=2"]
    # the shipped policy by name, so that runs under the working tree's outputs/ are not what is evaluated
    asked = ["task=position", "eval.flight_model=jsbsim", f"eval.run={SHIPPED_DIR / 'position.pt'}", *budget]
    metrics = _evaluate(*asked, f"eval.out_dir={out}")
    printed = capsys.readouterr().out
    assert "jsbsim: 2/3 episodes flown" in printed and "jsbsim: 3/3 episodes flown" in printed
    assert metrics == json.loads((out / "metrics.json").read_text())
    assert (metrics["flight_model"], metrics["aircraft"]) == ("jsbsim", "f16")
    task = Task.from_config(PositionTaskConfig())
    plain = run_episodes(load_policy("position"), task, 3, metrics["seed"], num_envs=3, record=0)
    reference = summarize(plain, time_to_goal_ratio(task, plain))
    assert metrics["point_mass"]["success_rate"] == reference["success_rate"]
    assert metrics["point_mass"]["time_ratio_mean"] == reference["time_ratio_mean"]
    assert 0 <= metrics["flight_quality"]["altitude_error_mean_m"] <= metrics["flight_quality"]["altitude_error_max_m"]
    assert (out / "flight_models.png").stat().st_size > 10_000
    with pytest.raises(ConfigError, match="flies in still air"):
        _evaluate(*asked, "task.wind_speed=5", f"eval.out_dir={tmp_path / 'refused'}")
    assert not (tmp_path / "refused").exists()


def test_an_aircraft_that_cannot_fly_the_task_is_refused_in_one_line() -> None:
    task = Task.from_config(PositionTaskConfig())
    with pytest.raises(ConfigError, match=r"^eval.aircraft=c172x: JSBSim could not trim c172x level at v=200.0 m/s"):
        check_aircraft(task, "c172x")  # a Cessna 172 at 200 m/s
    with pytest.raises(ConfigError, match=r"^eval.aircraft=nonesuch: JSBSim could not load the aircraft model"):
        check_aircraft(task, "nonesuch")
    check_aircraft(task, "f16")


@pytest.mark.parametrize("task", ["intercept", "tail_entry"])
def test_a_moving_target_flies_its_own_motion_beside_the_jsbsim_aircraft(task: str) -> None:
    from ddpg_uav.envs.intercept import InterceptVectorEnv, TailEntryVectorEnv
    from ddpg_uav.jsbsim.envs import JSBSIM_ENVS

    point_type = InterceptVectorEnv if task == "intercept" else TailEntryVectorEnv
    params = {"target_motion": "turn"}
    on_jsbsim, point_mass = JSBSIM_ENVS[task](2, params), point_type(2, params)
    _, info_a = on_jsbsim.reset(seed=4)
    _, info_b = point_mass.reset(seed=4)
    np.testing.assert_array_equal(info_a["target_state"], info_b["target_state"])
    for _ in range(50):  # 5 s straight: a turning target's path does not depend on ours
        _, _, _, _, info_a = on_jsbsim.step(np.zeros((2, 1)))
        _, _, _, _, info_b = point_mass.step(np.zeros((2, 1)))
    flat = [0, 1, 2, 3, 5]  # the target flies at our height (column 4): the JSBSim aircraft holds it to a metre
    np.testing.assert_allclose(info_a["target_state"][:, flat], info_b["target_state"][:, flat], rtol=0, atol=1e-9)
    np.testing.assert_allclose(info_a["state"][:, [3, 5]], info_b["state"][:, [3, 5]], atol=20.0)
    on_jsbsim.close()


def test_pure_pursuit_on_jsbsim_catches_an_evader_the_point_mass_catches() -> None:
    from ddpg_uav.config import InterceptTaskConfig
    from ddpg_uav.jsbsim.envs import JSBSimInterceptEnv
    from ddpg_uav.reference.guidance import make_guidance_law

    task = Task.from_config(InterceptTaskConfig(target_motion="evade"))
    law = make_guidance_law("pure_pursuit", "intercept", task.params)
    plain = run_episodes(law, task, 2, seed=11, num_envs=2, record=2)
    assert plain.success.all() and plain.start_states is not None and plain.targets is not None
    flown = run_episodes(law, task, 2, 11, 2, 2, starts=(plain.start_states, plain.targets),
                         make_env=lambda n: JSBSimInterceptEnv(n, task.params))  # fmt: skip
    assert flown.success.all()
    # the evader turns away from where our aircraft is, and JSBSim's rolls in and out lag the point mass's: the
    # chase is the same within a quarter of its time (measured: 228 / 218 and 433 / 379 decisions)
    np.testing.assert_allclose(flown.steps, plain.steps, rtol=0.25)
