"""DrM's dormant-ratio machinery (Xu et al. 2024; docs/methods/drm.md), as plain functions and one
hook-based monitor, so that the DrM mechanism of the backbone can be written next to its equations.

    m_i^l   = mean_batch |y_i^l|             y^l: the output of Linear layer l (pre-activation, pre-LayerNorm)
    beta    = sum_l #{i : m_i^l < tau_dorm mean_k m_k^l} / sum_l N_l          tau_dorm = 0.025, pooled over layers
    alpha   = clip(1 - rate beta, alpha_min, alpha_max)                         perturbation factor
    theta  <- alpha theta + (1 - alpha) theta_fresh                             Linear layers only
    sigma(beta)  = c / (1 + exp(-kappa (beta - beta*)))                         dormant-guided exploration std
                                                                                (c = 1 as DrM's code at HEAD; its first
                                                                                commit had 0.8 on DMC: decision 34)
    lambda(beta) = lambda* / (1 + exp(kappa_lambda (beta - beta*)))             weight of V in the critic target
    L_V     = mean( |tau_e - 1[u > 0]| u^2 ),  u = V(sg h) - min_k Q_k(sg h, a)   expectile regression

DrM's mechanism (srl/agents/mechanisms/drm.py) is built from these.
"""

import contextlib
import math

import torch
import torch.nn as nn



class DormantMonitor:
    """Forward hooks on every ``nn.Linear`` of ``module``; while :meth:`recording`, each forward pass is
    reduced to per-unit mean absolute outputs, from which :meth:`ratio` gives beta.

    The hooks read the outputs of a forward pass the update makes anyway (the actor's), detached, so the
    ratio costs a reduction per layer and no extra forward.
    """

    def __init__(self, module, threshold=0.025):
        self.threshold = threshold
        self.layers = [m for m in module.modules() if isinstance(m, nn.Linear)]
        self._means = {}
        self._active = False
        self._handles = [layer.register_forward_hook(self._hook) for layer in self.layers]

    def _hook(self, layer, inputs, output):
        if self._active:
            flat = output.detach().float().reshape(-1, output.shape[-1])
            self._means[layer] = flat.abs().mean(0)

    @contextlib.contextmanager
    def recording(self):
        self._means = {}
        self._active = True
        try:
            yield self
        finally:
            self._active = False

    def ratio(self):
        """beta of the last recorded forward pass, pooled over every Linear layer."""
        if len(self._means) != len(self.layers):
            raise RuntimeError("DormantMonitor.ratio needs one recorded forward pass through every Linear layer")
        return dormant_ratio(list(self._means.values()), self.threshold)

    def remove(self):
        for handle in self._handles:
            handle.remove()


def dormant_ratio(unit_means, threshold=0.025):
    """Pooled dormant fraction of per-layer mean absolute outputs ``[m^1 (N_1,), m^2 (N_2,), ...]``."""
    dormant = sum(int((m < threshold * m.mean()).sum()) for m in unit_means)
    return dormant / sum(m.numel() for m in unit_means)


def perturb_factor(beta, rate=2.0, min_factor=0.2, max_factor=1.0):
    """alpha = clip(1 - rate beta, min_factor, max_factor): how much of the trained weights a reset keeps."""
    return min(max(1.0 - rate * beta, min_factor), max_factor)


@torch.no_grad()
def perturb_linear_(module, factor):
    """theta <- factor theta + (1 - factor) theta_fresh for the weights and biases of every Linear layer,
    theta_fresh a fresh DrQ-v2 initialisation (``weight_init``: orthogonal weight, zero bias, so biases shrink
    by ``factor``).
    Convolutions and LayerNorms are left alone, as in DrM. Returns the names of the parameters changed."""
    changed = []
    for name, layer in module.named_modules():
        if not isinstance(layer, nn.Linear):
            continue
        fresh = {"weight": nn.init.orthogonal_(torch.empty_like(layer.weight)), "bias": 0.0}  # weight_init's
        for param_name, param in layer.named_parameters(recurse=False):
            param.lerp_(torch.as_tensor(fresh[param_name], dtype=param.dtype, device=param.device), 1.0 - factor)
            changed.append(f"{name}.{param_name}" if name else param_name)
    return changed


def dormant_std(beta, temp=10.0, target=0.2):
    """DrM's exploration std from beta: 0.5 at beta = target, towards 1 when dormant, towards 0 when awake."""
    return 1.0 / (1.0 + math.exp(-temp * (beta - target)))


def target_lambda(beta, lambda_max, temp=50.0, target=0.2):
    """DrM's weight of the expectile value in the critic target (DMC and Adroit): ~0 while dormant."""
    return lambda_max / (1.0 + math.exp(temp * (beta - target)))


def expectile_loss(value, q, expectile):
    """mean(w u^2), u = value - q, w = expectile where u < 0 else 1 - expectile (V fits the upper expectile)."""
    u = value - q
    weight = torch.where(u < 0, expectile, 1.0 - expectile)
    return (weight * u.pow(2)).mean()
