"""The moving-target guidance laws (ddpg_uav/reference/guidance.py): their formulas, and that each succeeds on
most straight-target starts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddpg_uav.envs.intercept import InterceptVectorEnv, TailEntryVectorEnv
from ddpg_uav.reference.guidance import (
    GuidanceLaw,
    fly_first_episodes,
    guidance_laws_for,
    make_guidance_law,
)

ENVS = {"intercept": InterceptVectorEnv, "tail_entry": TailEntryVectorEnv}
MOST = {"intercept": 0.9, "tail_entry": 0.55}


def _obs(distance: float, delta: float, aspect: float, closure: float, ratio: float) -> np.ndarray:
    return np.array([[distance / 10_000.0, delta / math.pi, aspect / math.pi, closure / 200.0, ratio, 0.0]])


def test_pn_is_n_times_the_line_of_sight_rate() -> None:
    p = InterceptVectorEnv(1).params
    obs = _obs(3000.0, 0.2, -0.4, 150.0, 0.6)
    los_rate = (200.0 * math.sin(0.2) - 0.6 * 200.0 * math.sin(-0.4)) / 3000.0  # (v sin delta - v_T sin A) / R
    for n, name in ((3.0, "pn3"), (4.0, "pn4")):
        law = make_guidance_law(name, "intercept", p)
        assert law.rate(obs)[0] == pytest.approx(n * los_rate)
        # d psi/dt = -g N_a / v: a = -w_c / (g na_max / v)
        assert law(obs)[0, 0] == pytest.approx(-n * los_rate / (p.g * p.na_max / p.speed), rel=1e-6)


def test_lead_pursuit_aims_at_the_collision_course_and_the_impact_law_adds_its_bias() -> None:
    p = TailEntryVectorEnv(1).params
    lead = make_guidance_law("lead_pursuit", "tail_entry", p)
    delta_star = math.asin(0.6 * math.sin(-0.4))  # v sin(delta*) = v_T sin(A)
    assert lead.rate(_obs(3000.0, delta_star, -0.4, 150.0, 0.6))[0] == pytest.approx(0.0, abs=1e-9)
    impact = make_guidance_law("impact_angle", "tail_entry", p)
    pn4 = make_guidance_law("pn4", "tail_entry", p)
    obs = _obs(3000.0, 0.2, -0.4, 150.0, 0.6)
    assert impact.rate(obs)[0] - pn4.rate(obs)[0] == pytest.approx(2.0 * -0.4 / (3000.0 / 150.0))  # 2 A / t_go
    behind = _obs(3000.0, 2.5, 0.0, -100.0, 0.6)  # target behind on the left: full-rate left turn
    assert all(make_guidance_law(n, "tail_entry", p)(behind)[0, 0] == -1.0 for n in guidance_laws_for("tail_entry"))


def test_unknown_laws_and_observations_are_refused() -> None:
    p = InterceptVectorEnv(1).params
    with pytest.raises(ValueError, match="impact_angle"):
        make_guidance_law("impact_angle", "intercept", p)
    with pytest.raises(ValueError, match="law"):
        GuidanceLaw("pn5", p)
    with pytest.raises(ValueError, match="shape"):
        make_guidance_law("pn3", "intercept", p)(np.zeros((2, 4)))


@pytest.mark.parametrize("task", ["intercept", "tail_entry"])
def test_each_law_succeeds_on_most_straight_target_starts(task: str) -> None:
    for name in guidance_laws_for(task):
        env = ENVS[task](40, {"target_motion": "straight"})
        success, flight, starts, targets = fly_first_episodes(env, make_guidance_law(name, task, env.params), 3)
        assert success.mean() >= MOST[task], f"{name}: {success.mean():.0%}"
        assert (flight[success] > 0).all() and starts.shape == (40, 6) and targets.shape == (40, 10)
