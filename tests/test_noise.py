"""Exploration noise N(t) of eq. (24): OU mean reversion, stationary variance, per-env reset, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_uav.agent.noise import GaussianNoise, OrnsteinUhlenbeckNoise

THETA, SIGMA, DT = 0.15, 0.2, 0.1  # AgentConfig defaults, paper decision cycle


def _ou(num_envs: int, seed: int = 0, sigma: float = SIGMA, mu: float = 0.0) -> OrnsteinUhlenbeckNoise:
    return OrnsteinUhlenbeckNoise(num_envs, 1, THETA, sigma, mu, DT, np.random.default_rng(seed))


def test_ou_mean_reversion_is_exact_without_diffusion() -> None:
    ou = _ou(3, sigma=0.0, mu=0.5)
    ou.state[:] = np.array([[2.0], [-1.0], [0.5]])
    start = ou.state.copy()
    for _ in range(40):
        x = ou.sample()
    # x_k = mu + (x_0 - mu)(1 - theta dt)^k
    np.testing.assert_allclose(x, 0.5 + (start - 0.5) * (1 - THETA * DT) ** 40, rtol=1e-12)


def test_ou_mean_reverts_on_average_with_noise() -> None:
    ou = _ou(20_000, seed=1, mu=0.3)
    ou.state[:] = 2.0
    for _ in range(50):
        x = ou.sample()
    expected_mean = 0.3 + 1.7 * (1 - THETA * DT) ** 50
    se = np.sqrt(ou.stationary_variance / 20_000)  # the variance so far is below stationary: conservative
    assert abs(x.mean() - expected_mean) < 4 * se


def test_ou_stationary_variance_of_the_discrete_form() -> None:
    n = 10_000
    ou = _ou(n, seed=2)
    for _ in range(1000):  # (1 - theta dt)^2000 ~ 1e-13: stationary
        x = ou.sample()
    discrete = SIGMA**2 * DT / (1 - (1 - THETA * DT) ** 2)
    assert ou.stationary_variance == pytest.approx(discrete)
    assert discrete == pytest.approx(SIGMA**2 / (2 * THETA), rel=0.01)  # continuous limit, theta dt = 0.015
    # sample variance over n independent envs: relative standard error sqrt(2 / n) = 1.4%; allow 4 SE
    assert x.var() == pytest.approx(discrete, rel=4 * np.sqrt(2 / n))
    assert abs(x.mean()) < 4 * np.sqrt(discrete / n)


def test_ou_is_temporally_correlated_with_coefficient_one_minus_theta_dt() -> None:
    ou = _ou(20_000, seed=3)
    for _ in range(1000):
        x0 = ou.sample()
    x1 = ou.sample()
    corr = np.corrcoef(x0[:, 0], x1[:, 0])[0, 1]
    assert corr == pytest.approx(1 - THETA * DT, abs=0.01)


def test_ou_reset_by_mask_restarts_only_those_envs() -> None:
    ou = OrnsteinUhlenbeckNoise(4, 2, THETA, SIGMA, 0.1, DT, np.random.default_rng(0))
    for _ in range(5):
        ou.sample()
    before = ou.state.copy()
    mask = np.array([True, False, True, False])
    ou.reset(mask)
    np.testing.assert_array_equal(ou.state[mask], 0.1)
    np.testing.assert_array_equal(ou.state[~mask], before[~mask])
    ou.reset()
    np.testing.assert_array_equal(ou.state, 0.1)
    with pytest.raises(ValueError, match="mask must be a bool array of shape"):
        ou.reset(np.array([1, 0, 1, 0]))


def test_noise_is_reproducible_from_the_seed_and_independent_per_env() -> None:
    a, b, c = _ou(8, seed=5), _ou(8, seed=5), _ou(8, seed=6)
    xa = np.stack([a.sample() for _ in range(10)])
    xb = np.stack([b.sample() for _ in range(10)])
    xc = np.stack([c.sample() for _ in range(10)])
    np.testing.assert_array_equal(xa, xb)
    assert not np.array_equal(xa, xc)
    assert len(np.unique(xa[-1, :, 0])) == 8  # each env its own sample
    ga, gb = (GaussianNoise(8, 1, 0.1, np.random.default_rng(5)) for _ in range(2))
    np.testing.assert_array_equal(ga.sample(), gb.sample())


def test_gaussian_noise_statistics_and_interface() -> None:
    g = GaussianNoise(50_000, 2, 0.3, np.random.default_rng(0))
    x = g.sample()
    assert x.shape == (50_000, 2)
    assert x.std() == pytest.approx(0.3, rel=0.02) and abs(x.mean()) < 0.01
    g.reset(np.ones(50_000, dtype=bool))  # no state; shares the OU interface
    with pytest.raises(ValueError, match="mask must be"):
        g.reset(np.ones(3, dtype=bool))


def test_bad_parameters_raise() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="theta must satisfy"):
        OrnsteinUhlenbeckNoise(2, 1, 25.0, SIGMA, 0.0, DT, rng)
    with pytest.raises(ValueError, match="dt must be"):
        OrnsteinUhlenbeckNoise(2, 1, THETA, SIGMA, 0.0, 0.0, rng)
    with pytest.raises(ValueError, match="sigma must be"):
        GaussianNoise(2, 1, -1.0, rng)
    with pytest.raises(ValueError, match="rng must be a numpy.random.Generator"):
        GaussianNoise(2, 1, 0.1, 0)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["ou", "gaussian"])
def test_state_dict_round_trip_continues_the_same_samples(kind: str) -> None:
    def make(seed: int):
        rng = np.random.default_rng(seed)
        return _ou(3, seed) if kind == "ou" else GaussianNoise(3, 1, SIGMA, rng)

    noise = make(5)
    for _ in range(7):
        noise.sample()
    saved = noise.state_dict()
    expected = [noise.sample() for _ in range(5)]
    other = make(99)  # another seed and (for OU) another process value: both come from the state dict
    other.load_state_dict(saved)
    np.testing.assert_array_equal(np.stack([other.sample() for _ in range(5)]), np.stack(expected))


def test_ou_state_dict_of_another_shape_is_refused() -> None:
    with pytest.raises(ValueError, match="noise state has shape"):
        _ou(2).load_state_dict(_ou(3).state_dict())
