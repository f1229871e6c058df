"""ddpg_uav.agent.nstep: n-step returns against a per-episode reference, episode ends (terminal and time limit),
n = 1, and an exact save / restore in the middle of a stream."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_uav.agent.nstep import NStepCollector

OBS, ACT = 3, 1


def _stream(num_envs: int, steps: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """Random vector steps (obs, action, reward, next_obs, terminated, ended) with episodes ending at random,
    by termination or by truncation; each env's obs carry (env, decision, episode) so rows can be traced."""
    rng = np.random.default_rng(seed)
    episode = np.zeros(num_envs, dtype=int)
    t = np.zeros(num_envs, dtype=int)
    out = []
    for _ in range(steps):
        obs = np.stack([np.arange(num_envs), t, episode], axis=1).astype(np.float32)
        nxt = obs + np.array([0, 1, 0], dtype=np.float32)
        action = rng.uniform(-1, 1, (num_envs, ACT)).astype(np.float32)
        reward = rng.standard_normal(num_envs).astype(np.float32)
        terminated = rng.random(num_envs) < 0.08
        truncated = ~terminated & (rng.random(num_envs) < 0.05)
        ended = terminated | truncated
        out.append((obs, action, reward, nxt, terminated, ended))
        t = np.where(ended, 0, t + 1)
        episode = episode + ended
    return out


def _reference(stream: list[tuple[np.ndarray, ...]], n: int, gamma: float) -> list[tuple]:
    """Textbook n-step transitions (Sutton and Barto eq. 7.1), episode by episode for each env: every decision
    t of an episode that has ended, with m = min(n, T - t), R = sum_k gamma^k r_{t+k}, s_{t+m}, terminated only if
    s_{t+m} is the episode's terminal state, discount gamma^m."""
    num_envs = stream[0][0].shape[0]
    rows = []
    for e in range(num_envs):
        episode: list[tuple] = []
        for obs, action, reward, nxt, terminated, ended in stream:
            episode.append((obs[e], action[e], float(reward[e]), nxt[e], bool(terminated[e])))
            if ended[e]:
                T = len(episode)
                for t in range(T):
                    m = min(n, T - t)
                    ret = sum(gamma**k * episode[t + k][2] for k in range(m))
                    last = episode[t + m - 1]
                    rows.append(
                        (
                            tuple(episode[t][0]),
                            tuple(episode[t][1]),
                            ret,
                            tuple(episode[t][3]),
                            t + m == T and last[4],
                            tuple(last[3]),
                            gamma**m,
                        )
                    )
                episode = []
    return rows


def _rows(batches: list) -> list[tuple]:
    return [
        (
            tuple(b.observations[i]),
            tuple(b.actions[i]),
            float(b.returns[i]),
            tuple(b.next_observations[i]),
            bool(b.terminated[i]),
            tuple(b.bootstrap_observations[i]),
            float(b.discounts[i]),
        )
        for b in batches
        for i in range(len(b.returns))
    ]


def _key(row: tuple) -> tuple:
    return row[0]  # (env, decision, episode) names a decision uniquely


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_matches_the_per_episode_reference(n: int) -> None:
    gamma = 0.97
    stream = _stream(num_envs=4, steps=300, seed=n)
    collector = NStepCollector(n, gamma, 4, OBS, ACT)
    got = _rows([collector.push(*step) for step in stream])
    want = _reference(stream, n, gamma)
    # everything of an ended episode is out; what is still pending belongs to the episodes still running
    ended_keys = {_key(r) for r in want}
    done = sorted((r for r in got if _key(r) in ended_keys), key=_key)
    assert len(done) == len(want) == len(ended_keys)
    for g, w in zip(done, sorted(want, key=_key)):
        assert g[0] == w[0] and g[1] == w[1] and g[3] == w[3] and g[4] == w[4] and g[5] == w[5], (g, w)
        assert g[2] == pytest.approx(w[2], rel=1e-12, abs=1e-12) and g[6] == pytest.approx(w[6], rel=1e-15)
    running = [r for r in got if _key(r) not in ended_keys]
    assert all(r[6] == pytest.approx(gamma**n) and not r[4] for r in running)  # complete n-step returns only
    assert len(got) + collector.pending == sum(len(s[2]) for s in stream)  # every decision once, none lost


def test_one_step_is_the_transition_itself() -> None:
    stream = _stream(num_envs=3, steps=50, seed=7)
    collector = NStepCollector(1, 0.99, 3, OBS, ACT)
    for obs, action, reward, nxt, terminated, ended in stream:
        b = collector.push(obs, action, reward, nxt, terminated, ended)
        np.testing.assert_array_equal(b.observations, obs)
        np.testing.assert_array_equal(b.actions, action)
        np.testing.assert_array_equal(b.returns.astype(np.float32), reward)
        np.testing.assert_array_equal(b.next_observations, nxt)
        np.testing.assert_array_equal(b.bootstrap_observations, nxt)
        np.testing.assert_array_equal(b.terminated, terminated)
        np.testing.assert_array_equal(b.discounts, np.full(3, 0.99))
    assert collector.pending == 0


def test_a_terminal_end_stops_the_bootstrap_and_a_time_limit_keeps_it() -> None:
    gamma = 0.5
    c = NStepCollector(3, gamma, 2, 1, 1)
    obs = lambda v: np.array([[v], [10 + v]], np.float32)  # noqa: E731
    a = np.zeros((2, 1), np.float32)
    r = np.array([1.0, 1.0], np.float32)
    no = np.zeros(2, bool)
    assert len(c.push(obs(0), a, r, obs(1), no, no).returns) == 0
    # env 0 terminates after two decisions, env 1 is truncated there
    b = c.push(obs(1), a, r, obs(2), np.array([True, False]), np.array([True, True]))
    assert len(b.returns) == 4 and c.pending == 0
    np.testing.assert_allclose(b.returns, [1.5, 1.0, 1.5, 1.0])  # r + gamma r, then r
    np.testing.assert_array_equal(b.terminated, [True, True, False, False])
    np.testing.assert_allclose(b.discounts, [gamma**2, gamma, gamma**2, gamma])
    np.testing.assert_array_equal(b.bootstrap_observations[:, 0], [2, 2, 12, 12])
    np.testing.assert_array_equal(b.next_observations[:, 0], [1, 2, 11, 12])  # s_{t+1} stays one step on


def test_state_dict_resumes_the_stream_exactly() -> None:
    stream = _stream(num_envs=3, steps=120, seed=3)
    whole = NStepCollector(4, 0.9, 3, OBS, ACT)
    want = _rows([whole.push(*s) for s in stream])
    first = NStepCollector(4, 0.9, 3, OBS, ACT)
    got = _rows([first.push(*s) for s in stream[:57]])
    second = NStepCollector(4, 0.9, 3, OBS, ACT)
    second.load_state_dict(first.state_dict())
    got += _rows([second.push(*s) for s in stream[57:]])
    assert got == want


def test_refusals() -> None:
    with pytest.raises(ValueError, match="n must be >= 1"):
        NStepCollector(0, 0.9, 1, OBS, ACT)
    state = NStepCollector(3, 0.9, 2, OBS, ACT).state_dict()
    with pytest.raises(ValueError, match="n=3, gamma=0.9; this run has n=2"):
        NStepCollector(2, 0.9, 2, OBS, ACT).load_state_dict(state)
    with pytest.raises(ValueError, match="this run needs"):
        NStepCollector(3, 0.9, 4, OBS, ACT).load_state_dict(state)
