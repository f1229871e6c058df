"""Dryden turbulence: the MIL-F-8785C intensities, the exact discretisation's statistics, and how the envs fly it."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from ddpg_uav.envs import AttitudeVectorEnv, PositionParams, PositionVectorEnv, Turbulence
from ddpg_uav.evaluation.report import flight_air
from ddpg_uav.sim.turbulence import (
    FEET,
    SCALE_LENGTH,
    DrydenGusts,
    intensity,
    lateral_autocorrelation,
    longitudinal_autocorrelation,
)

DT, SPEED = 0.1, 200.0


def test_intensity_is_the_mil_f_8785c_table_interpolated_at_the_altitude() -> None:
    feet = 2500.0 / FEET  # 8,202 ft: between the table's 7,500 and 15,000 ft points
    share = (feet - 7500.0) / 7500.0
    for level, (low, high) in {
        Turbulence.LIGHT: (6.7, 4.6),
        Turbulence.MODERATE: (10.1, 8.0),
        Turbulence.SEVERE: (23.6, 22.1),
    }.items():
        assert intensity(level, 2500.0) == pytest.approx((low + share * (high - low)) * FEET, rel=1e-12)
    assert intensity(Turbulence.NONE, 2500.0) == 0.0
    assert SCALE_LENGTH == pytest.approx(533.4)
    with pytest.raises(ValueError, match="above 2000 ft"):
        intensity(Turbulence.LIGHT, 500.0)


def test_stationary_covariance_solves_the_lateral_filters_lyapunov_equation() -> None:
    t = SCALE_LENGTH / SPEED
    a = 1.0 / t
    system = np.array([[0.0, 1.0], [-a * a, -2.0 * a]])
    noise_in = np.array([[0.0], [a * a]])
    gusts = DrydenGusts(1.0, SCALE_LENGTH, SPEED, DT)
    cov = gusts._v_start @ gusts._v_start.T
    np.testing.assert_allclose(system @ cov + cov @ system.T + noise_in @ noise_in.T, 0.0, atol=1e-12)
    # the transition is the matrix exponential: compare with a fine Euler product
    fine = np.linalg.matrix_power(np.eye(2) + system * (DT / 100_000), 100_000)
    np.testing.assert_allclose(gusts._v_transition, fine, rtol=1e-4)


@pytest.mark.parametrize("sigma", [1.98, 7.15])
def test_sampled_gusts_have_the_models_variance_and_autocorrelation(sigma: float) -> None:
    """Over 2000 aircraft x 60 s: sample variance and autocorrelation at lags up to 2 correlation times, against
    the closed forms R_u = s^2 exp(-tau/T) and R_v = s^2 (1 - tau/2T) exp(-tau/T), T = L/V = 2.67 s. The
    tolerance, 4% of sigma^2, is ~6 standard errors of these estimates (about 44,000 independent samples)."""
    gusts = DrydenGusts(sigma, SCALE_LENGTH, SPEED, DT)
    rng = np.random.default_rng(5)
    state = gusts.stationary(rng, 2000)
    u, v = [], []
    for _ in range(600):
        u.append(gusts.longitudinal(state).copy())
        v.append(gusts.lateral(state).copy())
        gusts.advance(state, rng)
    series = {"u": np.array(u), "v": np.array(v)}
    closed = {"u": longitudinal_autocorrelation, "v": lateral_autocorrelation}
    correlation_time = SCALE_LENGTH / SPEED
    for name, x in series.items():
        assert abs(x.mean()) < 0.02 * sigma
        for lag in (0, 1, 10, round(correlation_time / DT), 2 * round(correlation_time / DT)):
            sample = float((x[: len(x) - lag] * x[lag:]).mean())
            expected = float(closed[name](lag * DT, sigma, SCALE_LENGTH, SPEED))
            assert sample == pytest.approx(expected, abs=0.04 * sigma**2), (name, lag)
    # the integral time scale of u is the model's T: R_u(T) = sigma^2 / e
    lag = round(correlation_time / DT)
    assert float((series["u"][:-lag] * series["u"][lag:]).mean()) / sigma**2 == pytest.approx(math.exp(-1), abs=0.03)


def test_no_turbulence_draws_nothing_and_saves_no_gust_state() -> None:
    plain, none = PositionVectorEnv(4), PositionVectorEnv(4, params={"turbulence": "none"})
    for env in (plain, none):
        env.reset(seed=2)
        for _ in range(600):  # through autoresets
            env.step(np.full((4, 1), -0.4))
    assert none.get_state() == plain.get_state() and "gust" not in plain.get_state()


def test_the_env_applies_each_gust_along_and_across_the_track() -> None:
    """Aircraft flying straight north: the gust's along-track part moves them north, the across-track part
    east (their right), each with the level's variance; the heading never changes (the gust moves the air)."""
    n = 2000
    params = {"turbulence": "moderate", "max_steps": 500}
    still, rough = PositionVectorEnv(n), PositionVectorEnv(n, params=params)
    start = np.tile([SPEED, 0.0, 0.0, 15_000.0, 2500.0, 25_000.0], (n, 1))
    for env in (still, rough):
        env.reset(seed=1, options={"state": start})
    moves = []
    for _ in range(5):
        before = rough._state[[3, 5]].copy() - still._state[[3, 5]]
        still.step(np.zeros((n, 1)))
        rough.step(np.zeros((n, 1)))
        moves.append((rough._state[[3, 5]] - still._state[[3, 5]] - before) / DT)
    sigma = rough.params.turbulence_intensity
    assert sigma == pytest.approx(intensity(Turbulence.MODERATE, 2500.0))
    north, east = np.concatenate(moves, axis=1)
    assert north.var() == pytest.approx(sigma**2, rel=0.08) and east.var() == pytest.approx(sigma**2, rel=0.08)
    assert abs(np.corrcoef(north, east)[0, 1]) < 0.05
    np.testing.assert_array_equal(rough._state[2], 0.0)


def test_turbulent_env_state_round_trips_and_continues_bit_for_bit() -> None:
    env = PositionVectorEnv(8, params={"turbulence": "severe", "wind_speed": 5.0})
    env.reset(seed=4)
    for _ in range(50):
        env.step(np.full((8, 1), 0.2))
    copy = PositionVectorEnv(8, params={"turbulence": "severe", "wind_speed": 5.0})
    copy.set_state(env.get_state())
    for _ in range(600):
        a, b = env.step(np.full((8, 1), 0.2)), copy.step(np.full((8, 1), 0.2))
        np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(env._flight.air.gust, copy._flight.air.gust)


def test_turbulence_leaves_the_attitude_task_alone() -> None:
    """The heading is the aircraft's own: gusts move the air mass, not the aircraft's attitude. (Every episode
    of both, until the first autoreset, whose new starts come later in the rough env's random stream.)"""
    calm, rough = AttitudeVectorEnv(16), AttitudeVectorEnv(16, params={"turbulence": "severe"})
    start = {"state": [SPEED, 0.0, 0.0, 25_000.0, 2500.0, 25_000.0], "target": 2.0}  # the long way round
    calm.reset(seed=0, options=start)
    rough.reset(seed=0, options=start)
    for step in range(500):  # noqa: B007  (the step count is checked after the loop)
        a, b = calm.step(np.full((16, 1), 0.5)), rough.step(np.full((16, 1), 0.5))
        np.testing.assert_array_equal(a[1], b[1])
        np.testing.assert_array_equal(a[4]["final_obs"], b[4]["final_obs"])
        if (a[2] | a[3]).any():
            break
    assert step > 300 and np.hypot(*(a[4]["state"] - b[4]["state"])[:, [3, 5]].T).min() > 1.0


def test_bad_turbulence_params_are_refused() -> None:
    with pytest.raises(ValueError, match=r"turbulence must be one of \['none', 'light', 'moderate', 'severe'\]"):
        PositionParams(turbulence="storm")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="above 2000 ft"):
        PositionParams(turbulence=Turbulence.LIGHT, arena_height=1000.0)
    gym.make("UAVPosition-v0", params=PositionParams(turbulence=Turbulence.LIGHT)).reset(seed=0)


def test_a_report_says_what_air_was_flown() -> None:
    base = dict(PositionParams().__dict__)
    assert flight_air(base) == "still air"
    windy = {**base, "wind_speed": 10.0, "wind_direction": 90.0, "turbulence": "moderate"}
    assert flight_air(windy) == "wind 10 m/s from 90 deg, moderate Dryden turbulence (sigma 3.02 m/s)"
    ranged = {**base, "wind_speed": 0.0, "wind_speed_max": 20.0}
    assert flight_air(ranged) == "wind 0-20 m/s from a direction uniform per episode"
    assert flight_air({"env_id": "Pendulum-v1"}) is None
