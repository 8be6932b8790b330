"""DeepMind Control through real dm_control rendering (EGL, software on a CPU machine)."""

import numpy as np
import pytest

from srl.envs.dmc import DMCEnv


def test_pixels_are_single_uint8_frames_and_actions_are_normalised():
    env = DMCEnv("walker_walk", seed=0)
    obs, _ = env.reset()
    assert obs.shape == (3, 84, 84) and obs.dtype == np.uint8 and obs.std() > 0
    assert env.observation_space.shape == (3, 84, 84)
    assert env.action_space.shape == (6,) and env.action_space.low.min() == -1 and env.action_space.high.max() == 1
    obs2, reward, terminated, truncated, _ = env.step(np.ones(6, np.float32))
    assert obs2.shape == (3, 84, 84) and 0.0 <= reward <= 2.0  # two frames of reward in [0, 1]
    assert not terminated and not truncated
    env.close()


def test_quadruped_uses_camera_2():
    env = DMCEnv("quadruped_walk", seed=0)
    obs, _ = env.reset()
    view0 = env._env.physics.render(84, 84, camera_id=0).transpose(2, 0, 1)
    view2 = env._env.physics.render(84, 84, camera_id=2).transpose(2, 0, 1)
    assert np.array_equal(obs, view2) and not np.array_equal(obs, view0)
    env.close()


def test_time_limit_is_a_truncation_after_1000_frames():
    env = DMCEnv("cartpole_balance", seed=0, obs="states", action_repeat=4)
    env.reset()
    flags = [env.step(np.zeros(1, np.float32))[2:4] for _ in range(250)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])


def test_max_episode_frames_shortens_episodes():
    env = DMCEnv("cartpole_balance", seed=0, obs="states", action_repeat=2, max_episode_frames=20)
    env.reset()
    flags = [env.step(np.zeros(1, np.float32))[3] for _ in range(10)]
    assert flags == [False] * 9 + [True]


def test_states_are_the_flattened_observation_dict():
    env = DMCEnv("walker_walk", seed=0, obs="states")
    obs, _ = env.reset()
    assert obs.dtype == np.float32 and obs.shape == (24,) == env.observation_space.shape


def test_action_repeat_sums_rewards():
    one = DMCEnv("cartpole_balance", seed=3, obs="states", action_repeat=1)
    two = DMCEnv("cartpole_balance", seed=3, obs="states", action_repeat=2)
    one.reset(), two.reset()
    action = np.array([0.3], np.float32)
    steps = [one.step(action) for _ in range(2)]
    obs_two, reward_two, *_ = two.step(action)
    assert reward_two == pytest.approx(steps[0][1] + steps[1][1])
    assert np.array_equal(obs_two, steps[1][0])


def test_saved_rng_state_replays_the_same_episode_start():
    env = DMCEnv("walker_walk", seed=5, obs="states")
    env.reset()
    state = env.get_rng_state()
    first, _ = env.reset()
    env.set_rng_state(state)
    again, _ = env.reset()
    assert np.array_equal(first, again)
    other = DMCEnv("walker_walk", seed=6, obs="states").reset()[0]
    assert not np.array_equal(first, other)


@pytest.mark.slow
def test_fast_render_is_nearly_the_default_picture():
    default = DMCEnv("cartpole_swingup", seed=0)
    fast = DMCEnv("cartpole_swingup", seed=0, fast_render=True)
    no_msaa = DMCEnv("cartpole_swingup", seed=0, fast_render=True, msaa=False)
    frames = [env.reset()[0].astype(float) for env in (default, fast, no_msaa)]
    assert np.abs(frames[0] - frames[1]).mean() < 1.0
    assert np.abs(frames[0] - frames[2]).mean() < 3.0
    assert not np.array_equal(frames[0], frames[2])


@pytest.mark.slow
def test_reach_duplo_comes_from_the_manipulation_suite():
    env = DMCEnv("reach_duplo", seed=1)
    env.reset()
    state = env.get_rng_state()
    first, _ = env.reset()
    env.set_rng_state(state)
    again, _ = env.reset()
    assert first.shape == (3, 84, 84) and first.dtype == np.uint8 and env.action_space.shape == (9,)
    assert np.array_equal(first, again)
