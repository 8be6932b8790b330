"""The tanh-squashed Gaussian policy distribution of SAC (Haarnoja et al. 2018, appendix C), as DBC and
Kemertas et al. use it, with the action scaled to [-scale, scale] (their pendulum torque: 2).

    u ~ N(mu, sigma),   a = scale * tanh(u)
    log pi(a) = sum_d [ log N(u_d; mu_d, sigma_d) - log(scale (1 - tanh(u_d)^2)) ]
    log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))        (exact, and finite for any u)

DBC's and Kemertas et al.'s code writes the correction as log(relu(1 - a^2) + 1e-6) (``log_det="capped"``),
which stops at log(1e-6) = -13.8 for |u| > ~7; the identity above (``log_det="exact"``) is the same function
where that one is accurate. The SAC backbone (srl/agents/backbones/sac.py) uses it, capped by default as they do.
"""

import math

import torch
import torch.nn.functional as F

LOG_STD_BOUNDS = (-10.0, 2.0)  # DBC's actor: log sigma = min + (max - min) (tanh(x) + 1) / 2


def bounded_log_std(raw, bounds=LOG_STD_BOUNDS):
    low, high = bounds
    return low + 0.5 * (high - low) * (torch.tanh(raw) + 1.0)


LOG_DETS = ("exact", "capped")


class SquashedNormal:
    def __init__(self, mean, log_std, scale=1.0, log_det="exact"):
        if log_det not in LOG_DETS:
            raise ValueError(f"log_det={log_det!r} is not one of {', '.join(LOG_DETS)}")
        self.mean = mean
        self.log_std = log_std
        self.scale = scale
        self.capped = log_det == "capped"

    @property
    def mode(self):
        """The deterministic action: scale * tanh(mu)."""
        return self.scale * torch.tanh(self.mean)

    def rsample(self):
        """A reparameterised sample ``(a, log pi(a))``, summed over the action dimensions."""
        noise = torch.randn_like(self.mean)
        u = self.mean + noise * self.log_std.exp()
        return self.scale * torch.tanh(u), self._log_prob(u, noise)

    def log_prob_of_pre_squash(self, u):
        """log pi(scale tanh(u)) for pre-squash values u (the action alone loses u where tanh saturates)."""
        return self._log_prob(u, (u - self.mean) / self.log_std.exp())

    def _log_prob(self, u, noise):
        gaussian = -0.5 * noise.pow(2) - self.log_std - 0.5 * math.log(2 * math.pi)
        if self.capped:
            log_det = torch.log(F.relu(1.0 - torch.tanh(u).pow(2)) + 1e-6) + math.log(self.scale)
        else:
            log_det = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u)) + math.log(self.scale)
        return (gaussian - log_det).sum(-1, keepdim=True)
