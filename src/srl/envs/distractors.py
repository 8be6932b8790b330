"""Distractor dimensions for state observations, one mechanism for every suite that has states.

``N_m`` (``noise_dims``) multiplies the state: ``obs -> concat(obs, xi)`` with ``xi`` of size ``(N_m - 1) dim(S)``,
Kemertas & Aumentado-Armstrong's ``NoisyObservationWrapper``. Luo et al. (2025) append white noise the same way;
``scale`` is the noise's standard deviation (their ``noise_std``). ``kind="ar1"`` correlates each dimension over
time, ``xi_t = rho xi_(t-1) + sqrt(1 - rho^2) scale eps_t``, started from its stationary law at every reset, so
its marginal is the IID kind's and only the correlation differs between the two.

>>> noise = DistractorNoise(3, noise_dims=2, seed=0)
>>> noise.observe(np.zeros(3)).shape
(6,)
"""

import numpy as np

KINDS = ("iid", "ar1")


class DistractorNoise:
    def __init__(self, size, noise_dims, seed=None, scale=1.0, kind="iid", correlation=0.0):
        if noise_dims < 1:
            raise ValueError(f"noise_dims={noise_dims} must be at least 1")
        if kind not in KINDS:
            raise ValueError(f"noise_kind={kind} is not one of {', '.join(KINDS)}")
        if not 0 <= correlation < 1:
            raise ValueError(f"noise_correlation={correlation} must lie in [0, 1)")
        self.num_noise = (noise_dims - 1) * size
        self.size = size + self.num_noise
        self.scale, self.kind, self.correlation = float(scale), kind, float(correlation)
        self._previous = self.latest = None
        self.seed(seed)

    def seed(self, seed):
        # A child of the seed, so the noise is not the same stream as the task's own np.random.default_rng(seed).
        self.rng = np.random.default_rng(None if seed is None else np.random.SeedSequence(seed, spawn_key=(1,)))

    def draw(self, first=False):
        """Advance the distractors one simulator step (``first``: an episode's reset) and return them."""
        fresh = self.rng.standard_normal(self.num_noise)
        if self.kind == "ar1" and not first:
            fresh = self.correlation * self._previous + np.sqrt(1.0 - self.correlation ** 2) * fresh
        self._previous = fresh
        # Multiplying by 1.0 is exact, so the default scale keeps the unscaled stream bit for bit.
        self.latest = self.scale * fresh
        return self.latest

    def observe(self, observation, first=False):
        return np.concatenate([observation, self.draw(first)])

    # An AR(1) path restarts at every reset, and checkpoints fall between episodes: the generator is all the state.
    def get_state(self):
        return self.rng.bit_generator.state

    def set_state(self, state):
        self.rng.bit_generator.state = state
