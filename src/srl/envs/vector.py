"""N environments stepped together, each (for N > 1) in a worker process of its own.

A call goes out to every worker before any answer is awaited, so N simulators step and render in parallel
while the trainer waits once. gymnasium's ``AsyncVectorEnv`` does the same for plain gymnasium envs, but it
resets an environment by itself when its episode ends and offers no access to each simulator's RNG state;
checkpoints here are taken between episodes and restore every environment's generator, which needs both.
"""

import numpy as np

from srl.envs.process import ProcessEnv


def env_seed(seed, index):
    """The seed of training environment ``index``: ``seed`` itself for the first (one environment is the
    single-environment run), distinct streams derived from it for the others, apart from other runs' seeds."""
    if index == 0:
        return seed
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


class EnvGroup:
    def __init__(self, envs):
        self.envs = list(envs)
        self.observation_space = self.envs[0].observation_space
        self.action_space = self.envs[0].action_space

    def __len__(self):
        return len(self.envs)

    def _each(self, method, indices, args=None):
        """``getattr(env, method)(*args[k])`` for env ``indices[k]``, the workers all busy at once."""
        args = args if args is not None else [()] * len(indices)
        envs = [self.envs[i] for i in indices]
        if all(isinstance(env, ProcessEnv) for env in envs):
            for env, arg in zip(envs, args):
                env.send(method, *arg)
            answers, failure = [], None
            for env in envs:  # every answer read, even after a failure: none is left for the next call to misread
                try:
                    answers.append(env.receive())
                except Exception as error:  # noqa: BLE001 - the first one is raised below
                    failure = failure or error
            if failure is not None:
                raise failure
            return answers
        return [getattr(env, method)(*arg) for env, arg in zip(envs, args)]

    def reset(self, indices):
        return self._each("reset", indices)

    def step(self, indices, actions):
        return self._each("step", indices, [(action,) for action in actions])

    def take_render_seconds(self):
        return self._each("take_render_seconds", range(len(self)))

    def get_rng_state(self):
        return self._each("get_rng_state", range(len(self)))

    def set_rng_state(self, states):
        self._each("set_rng_state", range(len(self)), [(state,) for state in states])

    def close(self):
        for env in self.envs:
            env.close()
