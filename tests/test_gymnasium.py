"""Every suite is a gymnasium environment that passes gymnasium's own checker, unpatched, and every task is
registered (``gymnasium.make("srl/<suite>-<task>-v0", **keys)``) for code outside srl's trainer."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import srl  # noqa: F401  (registers the ids)
from srl.envs.catalog import TASKS


def checked(env_id, **keys):
    env = gymnasium.make(env_id, **keys)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's notes on unbounded state spaces, not failures
        check_env(env.unwrapped, skip_render_check=True)
    return env


@pytest.mark.parametrize("env_id,keys,shape", [
    ("srl/gym-continuous_cartpole-v0", {}, (4,)),
    ("srl/gym-sparse_pendulum-v0", {"noise_dims": 3}, (9,)),
    ("srl/dmc-cartpole_swingup-v0", {"obs": "states", "noise_dims": 2, "noise_kind": "ar1",
                                     "noise_correlation": 0.9}, (10,)),
    ("srl/dmc-cartpole_swingup-v0", {"background": "shapes"}, (3, 84, 84)),
])
def test_the_suites_pass_gymnasiums_checker(env_id, keys, shape):
    env = checked(env_id, **keys)
    assert env.observation_space.shape == shape
    first, _ = env.reset(seed=5)
    again, _ = env.reset(seed=5)
    np.testing.assert_array_equal(first, again)
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["srl/metaworld-reach-v0", "srl/adroit-door-v0"])
def test_the_robotics_suites_pass_it_too(env_id):
    checked(env_id).close()


def test_every_task_is_registered_with_its_keys():
    ids = {i for i in gymnasium.registry if i.startswith("srl/")}
    assert len(ids) == sum(len(tasks) for tasks in TASKS.values())
    cartpole = gymnasium.make("srl/gym-continuous_cartpole-v0")
    assert cartpole.unwrapped.sparsity == 0.01  # the training task of the preset
    dense = gymnasium.make("srl/gym-continuous_cartpole-v0", sparsity=1.0)
    assert dense.unwrapped.sparsity == 1.0
    pendulum = gymnasium.make("srl/gym-sparse_pendulum-v0", noise_dims=2, noise_scale=3.0)
    assert pendulum.unwrapped.sparsity == 0.1 and pendulum.observation_space.shape == (6,)
    obs, _ = pendulum.reset(seed=0)
    assert np.abs(obs[3:]).max() > 0  # the distractor dimensions are drawn
    obs, reward, terminated, truncated, _ = pendulum.step(pendulum.action_space.sample())
    assert reward in (0.0, 1.0) and not terminated
