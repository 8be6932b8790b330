"""Distractor dimensions of state observations: one mechanism (srl/envs/distractors.py) for dmc and gym."""

import numpy as np
import pytest

from srl.config import load_config
from srl.envs import make_env
from srl.envs import gym_sparse
from srl.envs.distractors import DistractorNoise
from srl.envs.dmc import DMCEnv
from srl.errors import UserError


def noise_path(env, base, steps=400):
    """The distractor part of ``steps`` observations, one episode long enough to hold them."""
    path = [env.reset()[0][base:]]
    action = np.zeros(env.action_space.shape, np.float32)
    for _ in range(steps - 1):
        obs, _, terminated, truncated, _ = env.step(action)
        assert not (terminated or truncated)
        path.append(obs[base:])
    return np.array(path, dtype=np.float64)


def lag_one(path):
    return float(np.mean([np.corrcoef(path[:-1, d], path[1:, d])[0, 1] for d in range(path.shape[1])]))


def test_dmc_states_get_n_m_times_the_state_and_keep_the_task_part():
    noisy, plain = DMCEnv("walker_walk", seed=2, obs="states", noise_dims=3), DMCEnv("walker_walk", 2, obs="states")
    obs = noisy.reset()[0]
    assert obs.shape == noisy.observation_space.shape == (72,) and obs.dtype == np.float32
    assert np.array_equal(obs[:24], plain.reset()[0])  # the noise has its own stream
    action = np.full(6, 0.2, np.float32)
    assert np.array_equal(noisy.step(action)[0][:24], plain.step(action)[0])


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_iid_distractors_have_the_scale_and_no_memory(scale):
    env = DMCEnv("cartpole_balance", seed=0, obs="states", action_repeat=1, noise_dims=3, noise_scale=scale)
    path = noise_path(env, base=5)
    assert path.shape == (400, 10)
    assert abs(path.std() / scale - 1) < 0.05  # 4000 draws: the std's own error is about 0.011
    assert abs(path.mean()) < 0.1 * scale and abs(lag_one(path)) < 0.05


@pytest.mark.parametrize("action_repeat", [1, 2])
def test_ar1_distractors_have_the_correlation_per_simulator_step_and_the_same_marginal(action_repeat):
    rho = 0.8
    env = DMCEnv("cartpole_balance", seed=1, obs="states", action_repeat=action_repeat, noise_dims=3,
                 noise_scale=2.0, noise_kind="ar1", noise_correlation=rho)
    path = noise_path(env, base=5)
    # Agent steps action_repeat simulator steps apart see rho ** action_repeat; the estimate's error is about 0.01.
    assert abs(lag_one(path) - rho ** action_repeat) < 0.05
    assert abs(path.std() / 2.0 - 1) < 0.15  # correlated draws: fewer independent ones than 4000


def test_the_gym_suite_uses_the_same_mechanism_and_its_default_stream():
    assert gym_sparse.DistractorNoise is DistractorNoise
    first = gym_sparse.GymSparseEnv("sparse_pendulum", seed=0, noise_dims=2).reset()[0][3:]
    expected = np.random.default_rng(np.random.SeedSequence(0, spawn_key=(1,))).standard_normal(3)
    assert np.array_equal(first, expected.astype(np.float32))  # the stream seeded runs were made with
    env = gym_sparse.GymSparseEnv("sparse_pendulum", seed=0, noise_dims=3, noise_scale=0.5, noise_kind="ar1",
                                  noise_correlation=0.9)
    path = noise_path(env, base=3, steps=200)
    assert abs(lag_one(path) - 0.9) < 0.08 and abs(path.std() / 0.5 - 1) < 0.3


def test_a_saved_state_replays_the_distractors():
    env = DMCEnv("cartpole_balance", seed=4, obs="states", noise_dims=2, noise_kind="ar1", noise_correlation=0.5)
    noise_path(env, 5, 20)
    state = env.get_rng_state()
    after = noise_path(env, 0, 20)
    resumed = DMCEnv("cartpole_balance", seed=9, obs="states", noise_dims=2, noise_kind="ar1", noise_correlation=0.5)
    resumed.set_rng_state(state)
    assert np.array_equal(noise_path(resumed, 0, 20), after)
    assert set(state) == {"task", "noise"}
    assert "task" not in DMCEnv("cartpole_balance", seed=4, obs="states").get_rng_state()  # older runs' format


def test_make_env_passes_the_keys_to_every_dmc_task():
    cfg = load_config(["task=dmc/cheetah_run", "obs=states", "noise_dims=2", "noise_scale=3"])
    env = make_env(cfg, 1)
    assert env.observation_space.shape == (34,) and np.abs(env.reset()[0][17:]).max() > 3  # 17 draws at std 3


@pytest.mark.parametrize("overrides,words", [
    (["task=dmc/walker_walk", "noise_dims=2"], "obs=states"),
    (["task=dmc/walker_walk", "obs=states", "noise_scale=2"], "noise_dims=1 adds none"),
    (["task=dmc/walker_walk", "obs=states", "noise_dims=2", "noise_kind=ar1"], "noise_correlation in (0, 1)"),
    (["task=dmc/walker_walk", "obs=states", "noise_dims=2", "noise_kind=ar1", "noise_correlation=1"], "(0, 1)"),
    (["task=dmc/walker_walk", "obs=states", "noise_dims=2", "noise_correlation=0.5"], "add noise_kind=ar1"),
    (["task=dmc/walker_walk", "obs=states", "noise_dims=2", "noise_kind=walk"], "noise_kind"),
])
def test_bad_distractor_settings_are_one_sentence(overrides, words):
    with pytest.raises(UserError) as info:
        load_config(overrides)
    assert words in str(info.value) and "\n" not in str(info.value)
