"""The endpoint task (UAVEndpoint-v0): point and entry heading together. Its own rules; the shared machinery
(checker, make_vec, seeding, single vs vector env, mirror symmetry, spaces) is in tests/test_envs.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddpg_uav.cli.optimal_times import main
from ddpg_uav.config import EndpointTaskConfig
from ddpg_uav.envs import (
    EndpointEnv,
    EndpointParams,
    EndpointPotential,
    EndpointVectorEnv,
    RewardForm,
    approach_path_length,
    approach_path_potential,
    attitude_reward,
    endpoint_potential,
    endpoint_success,
    position_reward,
    wrap_angle,
)
from ddpg_uav.envs.position import distance_and_bearing
from ddpg_uav.evaluation.episodes import run_episodes
from ddpg_uav.reference.baselines import baselines_for, make_baseline
from ddpg_uav.reference.optimum import endpoint_min_time, potential_correlations
from ddpg_uav.tasks import Task

CX = CZ = 25_000.0
H = 2_500.0


def _south_of_target(distance: float, heading: float = 0.0) -> list[float]:
    return [200.0, 0.0, heading, CX - distance, H, CZ]


def test_success_needs_the_ring_and_the_heading_at_the_same_decision() -> None:
    on_course, off_course = EndpointVectorEnv(1), EndpointVectorEnv(1)
    on_course.reset(seed=0, options={"state": _south_of_target(700.0), "target": [CX, CZ, 0.0]})
    off_course.reset(seed=0, options={"state": _south_of_target(700.0), "target": [CX, CZ, math.pi / 2]})
    for step in range(1, 30):  # noqa: B007  (the ending step is checked below)
        _, _, terminated, _, info = on_course.step(np.zeros((1, 1)))
        if terminated[0]:
            break
    assert info["success"][0] and step == math.ceil(200.0 / 20.0)  # 200 m to the ring at 20 m per decision
    for _ in range(40):  # straight through the whole ring, 90 deg off the target heading: no ending
        _, _, terminated, truncated, info = off_course.step(np.zeros((1, 1)))
        assert not terminated[0] and not truncated[0] and not info["success"][0]
    assert info["heading_error"][0] == pytest.approx(math.pi / 2)
    np.testing.assert_array_equal(
        endpoint_success(np.array([499.0, 499.0, 501.0]), np.array([0.17, 0.18, 0.0]), 500.0, 0.175),
        [True, False, False],
    )


def test_observation_is_the_papers_relative_quantities() -> None:
    env = EndpointVectorEnv(1)
    # 3 km east of the target, heading north; the target heading is west (+pi/2)
    obs, info = env.reset(options={"state": [200.0, 0.0, 0.0, CX, H, CZ + 3_000.0], "target": [CX, CZ, math.pi / 2]})
    p = env.params
    np.testing.assert_allclose(obs[0], [3_000.0 / p.d_max, 0.5, 0.5, 0.0], atol=1e-7)  # target to the left (west)
    assert set(info) >= {"success", "distance", "heading_error", "state", "target"}
    assert info["target"].shape == (1, 3)
    obs, *_ = env.step(np.ones((1, 1)))
    assert obs[0, 3] == pytest.approx(1.0)  # abs(N_a) / na_max of the action just applied
    single = EndpointEnv()
    _, single_info = single.reset(seed=1)
    assert isinstance(single_info["heading_error"], float) and single_info["target"].shape == (3,)


@pytest.mark.parametrize("form", [RewardForm.SHAPED, RewardForm.PAPER])
def test_rewards_are_the_documented_forms(form: RewardForm) -> None:
    assert EndpointParams().potential is EndpointPotential.APPROACH_PATH  # its own test below
    p = EndpointParams(reward=form, potential="heading_fade")
    env = EndpointVectorEnv(1, p)
    _, info = env.reset(options={"state": _south_of_target(2_500.0, 0.4), "target": [CX, CZ, -0.3]})
    distance0, heading0 = info["distance"], info["heading_error"]
    _, reward, *_, info = env.step(np.full((1, 1), 0.5))
    overload = np.array([2.0])
    if form is RewardForm.SHAPED:
        phi0 = endpoint_potential(distance0, np.zeros(1), heading0, p)
        phi1 = endpoint_potential(info["distance"], overload, info["heading_error"], p)
        expected = p.shaping_gamma * phi1 - phi0
    else:
        expected = position_reward(info["distance"], overload, p.d_max, p.na_max, 0.5, 0.5) + attitude_reward(
            info["heading_error"]
        )
    np.testing.assert_allclose(reward, expected, rtol=1e-12)
    # the potential's heading term fades in: none at heading_range and beyond, full at the target
    far = endpoint_potential(np.array([3_000.0]), np.zeros(1), np.array([0.0]), p)
    far_off = endpoint_potential(np.array([3_000.0]), np.zeros(1), np.array([math.pi / 2]), p)
    assert far[0] == far_off[0]
    near = endpoint_potential(np.array([0.0]), np.zeros(1), np.array([0.0]), p)
    near_off = endpoint_potential(np.array([0.0]), np.zeros(1), np.array([-math.pi]), p)
    assert near[0] - near_off[0] == pytest.approx(p.w_heading)


def test_approach_path_length_is_the_turn_straight_turn_estimate() -> None:
    r = 1_000.0
    # on the approach axis, pointing at the target: the distance alone
    assert approach_path_length(np.array([2_000.0]), np.zeros(1), np.zeros(1), r)[0] == 2_000.0
    # target 0.5 rad to the left, the target heading 0.2 rad to the left of the nose: turn 0.5 onto the line of
    # sight, fly it, turn 0.3 back to the right onto psi_T
    length = approach_path_length(np.array([2_000.0]), np.array([0.5]), np.array([0.2]), r)
    assert length[0] == pytest.approx(2_000.0 + r * (0.5 + 0.3))
    # the angle from the line of sight to psi_T wraps: 3.0 - (-3.0) = 6.0 rad is 2 pi - 6.0 the other way
    length = approach_path_length(np.array([2_000.0]), np.array([-3.0]), np.array([3.0]), r)
    assert length[0] == pytest.approx(2_000.0 + r * (3.0 + 2.0 * math.pi - 6.0))


def test_approach_path_potential_is_paid_as_shaping_and_tracks_the_optimum() -> None:
    p = EndpointParams()  # potential=approach_path
    env = EndpointVectorEnv(1, p)
    target = np.array([CX]), np.array([CZ])

    def phi(overload: float, info: dict) -> np.ndarray:
        s = env._state  # the env's own float64 state, not the float32 observation
        _, bearing = distance_and_bearing(s[3], s[5], *target, s[2])
        return approach_path_potential(info["distance"], bearing, np.full(1, overload), info["heading_error"], p)

    _, info = env.reset(options={"state": _south_of_target(2_500.0, 0.4), "target": [CX, CZ, -0.3]})
    phi0 = phi(0.0, info)
    _, reward, *_, info = env.step(np.full((1, 1), 0.5))
    phi1 = phi(2.0, info)
    np.testing.assert_allclose(reward, p.shaping_gamma * phi1 - phi0, rtol=1e-12)
    s = env._state
    _, bearing = distance_and_bearing(s[3], s[5], *target, s[2])
    length = approach_path_length(info["distance"], bearing, info["heading_error"], p.turn_radius)
    assert phi1[0] == pytest.approx(0.5 * (p.d_max - length[0]) / p.d_max + 0.5 * (p.na_max - 2.0) / p.na_max)
    with pytest.raises(ValueError, match="potential must be one of"):
        EndpointParams(potential="optimum")
    # nearer the ideal potential (minus the time to go) than the default's
    corr = potential_correlations(400, seed=3, progress=False)
    assert corr["approach_path"]["pearson"] > corr["heading_fade"]["pearson"] + 0.1
    assert corr["poses"]["counted"] + corr["poses"]["in_success_set"] == 400


def test_optimum_command_prints_the_potentials_correlations(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--potentials", "--starts", "50", "--seed", "2"]) == 0
    printed = capsys.readouterr().out
    assert '"approach_path"' in printed and '"heading_fade"' in printed and '"spearman"' in printed
    assert printed.startswith("50/50 poses\n")  # progress first, then the JSON
    with pytest.raises(SystemExit):
        main(["--potentials", "--follower"])


def test_starts_and_target_headings_are_the_stated_distribution() -> None:
    env = EndpointVectorEnv(4000)
    _, info = env.reset(seed=3)
    p = env.params
    assert p.start_distance_min <= info["distance"].min() and info["distance"].max() <= p.start_distance_max
    psi_t = info["target"][:, 2]
    assert psi_t.min() >= -math.pi and psi_t.max() < math.pi
    assert np.histogram(psi_t, bins=4, range=(-math.pi, math.pi))[0].min() > 900
    np.testing.assert_allclose(info["heading_error"], wrap_angle(psi_t - info["state"][:, 2]))


def test_the_task_object_measures_against_the_optimal_times() -> None:
    task = Task.from_config(EndpointTaskConfig())
    assert task.name == "endpoint" and task.env_id == "UAVEndpoint-v0"
    results = run_episodes(make_baseline("pure_pursuit", "endpoint", task.params), task, 40, 7, num_envs=40, record=2)
    assert results.start_states is not None and results.targets is not None
    p = task.params
    expected = endpoint_min_time(
        results.start_states[:, 3],
        results.start_states[:, 5],
        results.start_states[:, 2],
        results.targets[:, 0],
        results.targets[:, 1],
        results.targets[:, 2],
        p.speed,
        p.na_max,
        p.d_min,
        p.heading_tolerance,
        p.g,
    )
    np.testing.assert_array_equal(task.min_time(results.start_states, results.targets), expected)
    # pure pursuit reaches the point but ignores the heading: it fails most endpoint starts
    assert results.success is not None and 0.0 < results.success.mean() < 0.5
    assert baselines_for("endpoint") == ["random", "pure_pursuit"]
    fig = task.figure(results.trajectories)
    assert "Endpoint task" in fig.texts[0].get_text() and "heading error" in fig.axes[0].get_title()


def test_flying_the_optimal_dubins_path_succeeds_at_the_optimum() -> None:
    """The check of the metric: the optimum's own path, flown in the env with the same actions and dt, ends the
    episode never before the optimal time and within a decision of it. The path aims 20 m inside the ring and
    1 deg inside the heading window: the continuous optimum often grazes the rim on the window's edge, an
    instant the 0.1 s decisions can step over."""
    from ddpg_uav.reference.optimum import dubins_follower, endpoint_entry
    from ddpg_uav.sim.dubins import WORDS, dubins_actions, shortest_dubins

    p = EndpointParams()
    n = 40
    env = EndpointVectorEnv(n, p)
    _, info = env.reset(seed=17)
    s, t = info["state"], info["target"]
    where = (s[:, 3], s[:, 5], s[:, 2], t[:, 0], t[:, 1], t[:, 2], p.speed, p.na_max)
    best = endpoint_entry(*where, p.d_min, p.heading_tolerance, p.g)[0]
    aimed, entry = endpoint_entry(*where, p.d_min - 20.0, p.heading_tolerance - math.radians(1.0), p.g)
    path = shortest_dubins(s[:, [3, 5, 2]], entry, p.speed**2 / (p.g * p.na_max))
    np.testing.assert_allclose(path.length / p.speed, aimed, rtol=1e-9)
    radius = p.speed**2 / (p.g * p.na_max)
    plan = np.stack(
        [dubins_actions(path.segments[i], WORDS[path.word[i]], radius, p.speed, p.dt, p.max_steps) for i in range(n)]
    )
    ended = np.zeros(n, dtype=int)
    for k in range(p.max_steps):
        _, _, terminated, truncated, info = env.step(plan[:, k : k + 1])
        newly = (terminated | truncated) & (ended == 0)
        assert info["success"][newly].all()
        ended[newly] = k + 1
        if (ended > 0).all():
            break
    flown = ended * p.dt
    assert (ended > 0).all() and (flown >= best - 1e-9).all()  # never faster than the optimum
    assert (flown <= aimed + p.dt + 1e-6).all()  # the aimed path's time, up to the decision grid
    assert float(np.mean(flown / best)) < 1.01
    check = dubins_follower(n, 17)  # the command line's figure (python -m ddpg_uav.cli.optimal_times --follower)
    assert check["success_rate"] == 1.0 and check["time_ratio_mean"] == pytest.approx(float(np.mean(flown / best)))
