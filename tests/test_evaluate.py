"""The evaluation loop against episodes rolled out by hand on a twin of its environment."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from srl.agents import make_agent
from srl.config import load_config
from srl.envs import FrameStack, make_env
from srl.training.evaluate import evaluate

TASK = ["task=gym/continuous_cartpole", "obs=states", "frame_stack=2", "action_repeat=2", "hidden_dim=32",
        "num_eval_episodes=3", "max_episode_frames=60"]


def agent_and_envs(seed=3):
    cfg = load_config(TASK)
    envs = [make_env(cfg, seed, evaluation=True, process=False) for _ in range(2)]
    torch.manual_seed(0)
    agent = make_agent(cfg, (envs[0].observation_space.shape[0] * 2,), torch.float32,
                       envs[0].action_space.shape[0], "cpu")
    return cfg, agent, envs


def by_hand(agent, env, cfg, step):
    """Each episode's summed reward and its length in simulator frames, the policy's mean acting on a stack of 2."""
    rewards, lengths = [], []
    for _ in range(cfg.num_eval_episodes):
        obs, _ = env.reset()
        stack = FrameStack(2)
        stacked, total, steps, done = stack.reset(obs), 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.act(stacked, step, eval_mode=True))
            stacked, total, steps, done = stack.push(obs), total + reward, steps + 1, terminated or truncated
        rewards.append(total)
        lengths.append(2 * steps)
    return rewards, lengths


def test_an_evaluation_is_the_mean_of_its_episodes_of_the_mean_action():
    cfg, agent, (env, twin) = agent_and_envs()
    row, frames = evaluate(agent, env, cfg, step=50, proprio_of=lambda info: None)
    rewards, lengths = by_hand(agent, twin, cfg, step=50)
    assert len(set(rewards)) > 1  # episodes from different initial states: the mean is over them
    assert row["episode_reward"] == pytest.approx(np.mean(rewards))
    assert row["episode_length"] == pytest.approx(np.mean(lengths))
    assert frames == [] and "success_rate" not in row  # no recording asked, and the task reports no success


class SucceedsOnce(gym.Wrapper):
    """The real task, reporting success at one step of the episodes it names: evaluation must count an episode that
    succeeded at any step, not only at its last."""

    def __init__(self, env, episodes, at_step=3):
        super().__init__(env)
        self.episodes, self.at_step, self.episode, self.steps = set(episodes), at_step, -1, 0

    def reset(self, **kwargs):
        self.episode, self.steps = self.episode + 1, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        info = dict(info, success=self.episode in self.episodes and self.steps == self.at_step)
        return obs, reward, terminated, truncated, info


def test_an_episode_that_succeeded_at_any_step_counts_as_a_success():
    cfg, agent, (env, _) = agent_and_envs()
    row, _ = evaluate(agent, SucceedsOnce(env, episodes={0, 2}), cfg, step=50, proprio_of=lambda info: None)
    assert row["success_rate"] == pytest.approx(2 / 3)
