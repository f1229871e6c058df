"""Property-based tests (hypothesis) of the two native vector envs: for any start state inside the arena, any
target, either turn model and reward form, and any sequence of finite actions (also outside the Box, which
the env clips), every step gives finite observations, rewards and error measures, a distance >= 0 or a
heading error in [-pi, pi], and never an episode both terminated and truncated."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ddpg_uav.envs.attitude import AttitudeVectorEnv
from ddpg_uav.envs.params import AttitudeParams, PositionParams, RewardForm, TurnModel
from ddpg_uav.envs.position import PositionVectorEnv

N = 2
ARENA = (20_000.0, 2_000.0, 20_000.0)  # x, height, z [m]: small enough that random starts can leave it
SETTINGS = settings(max_examples=50, deadline=None)

finite = {"allow_nan": False, "allow_infinity": False}
states = st.lists(
    st.tuples(
        st.floats(20.0, 400.0, **finite),  # v [m/s]
        st.floats(-1.4, 1.4, **finite),  # theta [rad]: near the paper model's singularity at +-pi/2
        st.floats(-10.0, 10.0, **finite),  # psi_c [rad], deliberately not wrapped
        st.floats(0.0, ARENA[0], **finite),
        st.floats(0.0, ARENA[1], **finite),
        st.floats(0.0, ARENA[2], **finite),
    ),
    min_size=N,
    max_size=N,
)
actions = st.lists(st.lists(st.floats(-3.0, 3.0, **finite), min_size=N, max_size=N), min_size=1, max_size=60)
models = st.sampled_from(list(TurnModel))
rewards = st.sampled_from(list(RewardForm))


def _check_step(env, obs, reward, terminated, truncated, info) -> None:
    assert np.isfinite(obs).all() and np.isfinite(info["final_obs"]).all()
    assert np.isfinite(reward).all()
    assert not (terminated & truncated).any()
    assert np.isfinite(info[env.error_key]).all()
    if env.error_key == "distance":
        assert (info["distance"] >= 0.0).all()
    else:
        assert (np.abs(info["heading_error"]) <= math.pi).all()


def _step_all(env, steps) -> None:
    for row in steps:
        out = env.step(np.array(row).reshape(N, 1))
        _check_step(env, *out)


@SETTINGS
@given(
    start=states,
    target=st.tuples(st.floats(0.0, ARENA[0], **finite), st.floats(0.0, ARENA[2], **finite)),
    steps=actions,
    model=models,
    reward=rewards,
    max_steps=st.integers(1, 30),
)
def test_position_env_properties(start, target, steps, model, reward, max_steps) -> None:
    params = PositionParams(
        arena_x=ARENA[0], arena_height=ARENA[1], arena_z=ARENA[2], turn_model=model, reward=reward, max_steps=max_steps
    )
    env = PositionVectorEnv(N, params)
    obs, info = env.reset(seed=0, options={"state": np.array(start), "target": np.array(target)})
    assert np.isfinite(obs).all() and (info["distance"] >= 0.0).all()
    _step_all(env, steps)


@SETTINGS
@given(
    start=states,
    target=st.floats(-10.0, 10.0, **finite),
    steps=actions,
    model=models,
    reward=rewards,
    max_steps=st.integers(1, 30),
)
def test_attitude_env_properties(start, target, steps, model, reward, max_steps) -> None:
    params = AttitudeParams(
        arena_x=ARENA[0], arena_height=ARENA[1], arena_z=ARENA[2], turn_model=model, reward=reward, max_steps=max_steps
    )
    env = AttitudeVectorEnv(N, params)
    obs, info = env.reset(seed=0, options={"state": np.array(start), "target": np.full(N, target)})
    assert np.isfinite(obs).all() and (np.abs(info["heading_error"]) <= math.pi).all()
    _step_all(env, steps)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), steps=actions, model=models, attitude=st.booleans())
def test_env_drawn_starts_properties(seed, steps, model, attitude) -> None:
    """The env's own start distribution and autoresets (T = 10, so several episodes per example)."""
    env = (
        AttitudeVectorEnv(N, AttitudeParams(turn_model=model, max_steps=10))
        if attitude
        else PositionVectorEnv(N, PositionParams(turn_model=model, max_steps=10))
    )
    obs, _ = env.reset(seed=seed)
    assert np.isfinite(obs).all()
    _step_all(env, steps)
