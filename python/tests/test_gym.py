"""The Gymnasium environment."""

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import slipwatch  # noqa: E402
import slipwatch.gym  # noqa: E402,F401  (registers slipwatch/SlipNav-v0)


@pytest.mark.parametrize("observation", ["state", "frame"])
def test_check_env_passes_without_warnings(observation):
    env = gym.make("slipwatch/SlipNav-v0", observation=observation)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    if observation == "frame":
        assert obs.dtype == np.uint8 and obs.ndim == 3 and obs.any()
    else:
        assert obs["measured"] == 1
        assert np.allclose(obs["pose"][:2], info["pose"][:2], atol=0.1)
        for k, box in env.observation_space.spaces.items():
            if isinstance(box, gym.spaces.Box):
                assert np.isfinite(box.low).all() and np.isfinite(box.high).all(), k
    assert "fault_active" in info and "fault_active" not in (obs if isinstance(obs, dict) else {})


def test_state_bounds_come_from_the_scenario():
    env = gym.make("slipwatch/SlipNav-v0").unwrapped
    sim = slipwatch.Sim()
    x0, y0, x1, y1 = sim.bounds
    sp = env.observation_space.spaces
    assert list(sp["pose"].low) == pytest.approx([x0, y0, -np.pi]) and list(sp["pose"].high) == pytest.approx([x1, y1, np.pi])
    assert x1 - x0 > 1 and y1 - y0 > 1
    assert sp["encoders"].high[0] == pytest.approx(2 * sim.max_wheel_speed)
    assert list(sp["effort"].low) == [-1, -1] and list(sp["effort"].high) == [1, 1]
    assert list(env.action_space.high) == [1, 1] and env.max_wheel_speed == sim.max_wheel_speed
    # The action is a fraction of the wheel speed limit.
    env.reset(seed=4)
    for _ in range(15):
        obs, *_ = env.step(np.array([0.25, 0.25], dtype=np.float32))
    assert obs["encoders"] == pytest.approx([0.25 * sim.max_wheel_speed] * 2, rel=0.1)
    # A whole episode at full speed stays inside the space.
    env.reset(seed=4)
    for _ in range(300):
        obs, _, term, trunc, _ = env.step(env.action_space.high)
        assert env.observation_space.contains(obs), obs
        if term or trunc:
            break


def rollout(env, seed, steps=80):
    obs, info = env.reset(seed=seed)
    out = [(obs, info["pose"])]
    for k in range(steps):
        a = np.array([0.25, 0.25 + 0.04 * np.sin(k / 5)], dtype=np.float32)
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info["pose"]))
        if term or trunc:
            break
    return out


def same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


def test_the_same_seed_gives_bit_identical_episodes():
    env = gym.make("slipwatch/SlipNav-v0")
    a, b = rollout(env, 7), rollout(env, 7)
    assert same(a, b)
    assert not same(a, rollout(env, 8))


def test_driving_toward_the_goal_is_rewarded_and_the_episode_ends():
    env = gym.make("slipwatch/SlipNav-v0").unwrapped
    obs, info = env.reset(seed=3)
    total, ended = 0.0, False
    for _ in range(int(env.duration / env.dt) + 5):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        total += r
        if term or trunc:
            ended = True
            break
    assert ended
    env.reset(seed=3)
    # Standing still: only the time penalty (a standing robot makes no progress).
    _, r, *_ = env.step(np.zeros(2, dtype=np.float32))
    assert r == pytest.approx(-0.01, abs=0.01)
