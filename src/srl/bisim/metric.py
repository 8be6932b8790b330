"""Bisimulation math on batches of latents, with no agent code: pairs, distances, W2, the weak target.

Symbols follow the SRL appendix and docs/methods/srl.md: ``z`` latent states, ``P_psi`` the
latent model, ``f_theta`` the noise network, ``mu_c`` the margin's mean, ``gamma`` the discount, ``T`` the
number of unrolled steps of the weak operator.
"""

from typing import NamedTuple

import torch
import torch.nn.functional as F

DISTANCES = ("l2", "l1", "huber_elementwise")
TARGET_MODES = ("unrolled", "consecutive", "mean_margin", "margin_only")


def pair_permutation(batch_size, device=None, generator=None):
    """Pairs (i, perm[i]) from one uniformly random permutation of the batch (DBC, Kemertas et al., SRL's Rearrange)."""
    return torch.randperm(batch_size, device=device, generator=generator)


def latent_distance(z_i, z_j, kind="l2", eps=1e-12):
    """The encoder side of the loss.

    ``l2``: ||z_i - z_j||_2 (appendix D.1), as sqrt(sum (z_i - z_j)^2 + eps) so the gradient is finite at 0;
    ``l1``: ||z_i - z_j||_1; ``huber_elementwise``: DBC's smooth-L1 per dimension, shape (B, D), unreduced.
    """
    if kind == "l2":
        return ((z_i - z_j).pow(2).sum(-1) + eps).sqrt()
    if kind == "l1":
        return (z_i - z_j).abs().sum(-1)
    if kind == "huber_elementwise":
        return F.smooth_l1_loss(z_i, z_j, reduction="none")
    raise ValueError(f"distance {kind!r} is not one of {', '.join(DISTANCES)}")


def w2_diagonal_gaussian(mu_i, sigma_i, mu_j, sigma_j):
    """W2(N(mu_i, diag sigma_i^2), N(mu_j, diag sigma_j^2)) = sqrt(||mu_i - mu_j||^2 + ||sigma_i - sigma_j||^2).

    Closed form for Gaussians whose covariances commute (Givens & Shortt 1984); a deterministic model has
    sigma = 0 and this is ||mu_i - mu_j||_2.
    """
    return ((mu_i - mu_j).pow(2).sum(-1) + (sigma_i - sigma_j).pow(2).sum(-1)).sqrt()


class WeakTarget(NamedTuple):
    value: torch.Tensor  # (B,) T^(T)(s_i, s_j), or (B, D) element-wise; differentiable in theta only
    margin: torch.Tensor  # (B,) the first margin sample eps_0 = mu_c + xi_0 f_theta(z_i, z_j), detached
    f_theta: torch.Tensor  # (B,) f_theta averaged over the steps that drew a margin, detached


def w2_per_dimension(mu_i, sigma_i, mu_j, sigma_j):
    """DBC's element-wise form of W2: sqrt((mu_i - mu_j)^2 + (sigma_i - sigma_j)^2) per latent dimension, (B, D)."""
    return ((mu_i - mu_j).pow(2) + (sigma_i - sigma_j).pow(2)).sqrt()


def weak_bisim_target(z, actions, perm, latent_model, noise, gamma, mu_c, steps=None, mode="unrolled",
                      valid_steps=None, elementwise=False, generator=None):
    """The T-step weak-bisimulation target T^(T)(s_i, s_j), for pairs (i, perm[i]), with no gradient to z; each
    mode is a function of its own below (:func:`unrolled_target` and its alternatives).

    ``z``: (B, D) frozen latents; ``actions``: (B, T, A) replay actions a_t .. a_{t+T-1};
    ``latent_model(z, a)`` returns the next-latent distribution P_psi(.|z, a) as ``(mu, sigma)`` (sigma = 0
    for a deterministic model); ``noise(z_i, z_j)`` returns f_theta >= 0 of shape (B,).
    With z^0 = z, z^{k+1} = mu_psi(z^k, a_{t+k}) (the rollout follows the means), W_k the closed-form W2
    between the step-k predictions of the two members (||z_i^k - z_j^k||_2 for a deterministic model) and a
    fresh xi_k ~ N(0, 1) for every step:

    * ``unrolled`` (default, docs/decisions.md#d1): sum_{k<T} gamma^k eps_k + gamma^T W_T,
      eps_k = mu_c + xi_k f_theta(z_i^k, z_j^k): the weak operator F_W applied T times;
    * ``consecutive`` (alternative B): eps_0 + sum_{k=1}^{T} gamma^k W_k;
    * ``mean_margin`` (alternative C): as ``unrolled`` with eps_k = mu_c for k >= 1;
    * ``margin_only`` (a control, not a reading): sum_{k<T} gamma^k eps_k, no transition term, so the loss only
      pulls every pair towards one distance, about mu_c (1 + gamma + ...): apart or together, whichever side of it
      the latent starts (docs/decisions.md#d19; on the quickstart's trunk, together).

    ``elementwise`` (for DBC's element-wise distance) uses W2 per dimension, :func:`w2_per_dimension`, and
    returns a (B, D) target whose margins are shared by every dimension (as DBC broadcasts its reward term).
    ``valid_steps`` (B,) counts the actions inside each sample's episode; a pair is unrolled for
    K_ij = min(valid_i, valid_j) <= T steps (T^(K_ij)), as n-step returns stop at an episode's end.
    The margin's noise term stays differentiable in theta (reparameterisation); latents and model are frozen.
    """
    if mode not in TARGET_MODES:
        raise ValueError(f"target mode {mode!r} is not one of {', '.join(TARGET_MODES)}")
    steps = actions.shape[1] if steps is None else steps
    if steps < 1 or steps > actions.shape[1]:
        raise ValueError(f"steps={steps} needs 1 <= steps <= {actions.shape[1]} actions")
    latents, distances = _rollout(z, actions, perm, latent_model, steps, elementwise)
    drawn = []  # f_theta of every margin drawn

    def draw(k):
        """eps_k = mu_c + xi_k f_theta(zhat_i^k, zhat_j^k), xi_k ~ N(0, 1), differentiable in theta."""
        f = noise(latents[k], latents[k][perm])
        drawn.append(f)
        xi = torch.randn(f.shape, device=f.device, dtype=f.dtype, generator=generator)
        return mu_c + xi * f

    after_step, first_margin = _TARGETS[mode](draw, distances, gamma, mu_c, elementwise)
    target = after_step[-1]
    if valid_steps is not None:
        pair_steps = torch.minimum(valid_steps, valid_steps[perm]).clamp(1, steps).long()
        index = (pair_steps - 1).reshape(1, -1, *([1] * (target.dim() - 1))).expand(1, *target.shape)
        target = torch.stack(after_step).gather(0, index).squeeze(0)
    return WeakTarget(target, first_margin.detach(), torch.stack(drawn).mean(0).detach())


def _rollout(z, actions, perm, latent_model, steps, elementwise):
    """zhat^0 = sg z, zhat^{k+1} = mu_psi(zhat^k, a_{t+k}) (the rollout follows the means); returns the latents
    zhat^0 .. zhat^{T-1} and W_1 .. W_T, W_{k+1} the W2 between the pair's step-k predictions (per dimension for
    the element-wise distance). No gradient: latents and model are frozen in the target."""
    w2 = w2_per_dimension if elementwise else w2_diagonal_gaussian
    latent, latents, distances = z.detach(), [], []
    for k in range(steps):
        latents.append(latent)
        with torch.no_grad():
            mu, sigma = latent_model(latent, actions[:, k])
            distances.append(w2(mu, sigma, mu[perm], sigma[perm]).to(z.dtype))
        latent = mu.detach()
    return latents, distances


def _shared(margins, w, elementwise):
    return (margins[:, None] if elementwise else margins) + w  # one margin for every dimension


def unrolled_target(draw, distances, gamma, mu_c, elementwise):
    """T^(k) = sum_{l<k} gamma^l eps_l + gamma^k W_k for k = 1..T: the weak operator F_W applied k times, a fresh
    margin eps_l at every step. Returns [T^(1) .. T^(T)] and eps_0."""
    margins = torch.zeros(distances[0].shape[0], device=distances[0].device, dtype=distances[0].dtype)
    after_step, first = [], None
    for k, w in enumerate(distances):
        eps = draw(k)
        first = eps if first is None else first
        margins = margins + gamma**k * eps
        after_step.append(_shared(margins, gamma ** (k + 1) * w, elementwise))
    return after_step, first


def consecutive_target(draw, distances, gamma, mu_c, elementwise):
    """Alternative B: T^(k) = eps_0 + sum_{l=1}^{k} gamma^l W_l, one margin and the distances of every step."""
    eps = draw(0)
    margins = torch.zeros_like(eps) + eps
    after_step, total = [], 0.0
    for k, w in enumerate(distances):
        total = total + gamma ** (k + 1) * w
        after_step.append(_shared(margins, total, elementwise))
    return after_step, eps


def mean_margin_target(draw, distances, gamma, mu_c, elementwise):
    """Alternative C: as ``unrolled`` with eps_l = mu_c for l >= 1 (one noisy margin, then its mean)."""
    first = draw(0)
    margins = torch.zeros_like(first)
    after_step = []
    for k, w in enumerate(distances):
        eps = first if k == 0 else torch.full_like(margins, mu_c)
        margins = margins + gamma**k * eps
        after_step.append(_shared(margins, gamma ** (k + 1) * w, elementwise))
    return after_step, first


def margin_only_target(draw, distances, gamma, mu_c, elementwise):
    """The control: T^(k) = sum_{l<k} gamma^l eps_l, ``unrolled`` with every W at 0 (the model trains, unread)."""
    return unrolled_target(draw, [torch.zeros_like(w) for w in distances], gamma, mu_c, elementwise)


_TARGETS = {"unrolled": unrolled_target, "consecutive": consecutive_target, "mean_margin": mean_margin_target,
            "margin_only": margin_only_target}


# --- the rest of the behavioural-metric family (MICo, SimSR, RAP, DeepMDP) ---

def _sqrt(x, tol=1e-9):
    """sqrt(max(x, tol)): MICo's safe square root, whose gradient stays finite where x reaches 0."""
    return x.clamp_min(tol).sqrt()


def angular_distance(x, y, eps=1e-9):
    """theta(x, y) = atan2(sqrt(1 - cos^2), cos) in [0, pi], cos = <x, y> / (||x|| ||y|| + eps), MICo's base distance
    (google-research mico/atari/metric_utils.py ``cosine_distance``)."""
    cos = (x * y).sum(-1) / (x.norm(dim=-1) * y.norm(dim=-1) + eps)
    return torch.atan2(_sqrt(1.0 - cos.pow(2)), cos)


def mico_distance(x, y, beta, norm_weight=0.5):
    """U(x, y) = norm_weight (||x||^2 + ||y||^2) + beta theta(x, y): MICo's representation distance (norm_weight 1/2,
    beta 0.1 in metric_utils.py ``representation_distances``); RAP's reads norm_weight 1, beta 1e-6 (RAP_distance
    agent/rap.py, ``mico_angular``). Not a metric (U(x, x) = ||x||^2), a diffuse one: MICo's point."""
    return norm_weight * (x.pow(2).sum(-1) + y.pow(2).sum(-1)) + beta * angular_distance(x, y)


def cosine_distance(x, y, eps=1e-9):
    """1 - cos(x, y): SimSR's distance on L2-normalised latents (SimSR simsr_sac.py, ``compute_dis``)."""
    return 1.0 - F.cosine_similarity(x, y, dim=-1, eps=eps)


def all_pairs(x, y=None):
    """(x_i, y_j) for every ordered pair (i, j) of the batch, each (B * B, ...), row i * B + j (``y`` defaults to
    ``x``): MICo's and SimSR's all-against-all batches."""
    y = x if y is None else y
    batch = x.shape[0]
    return x.repeat_interleave(batch, dim=0), y.repeat(batch, *([1] * (y.dim() - 1)))


def gaussian_nll(mu, sigma, target):
    """mean[ 1/2 ((mu - target) / sigma)^2 + log sigma ]: a diagonal Gaussian's negative log-likelihood less its
    constant, the latent transition loss of DBC, DeepMDP, SimSR and RAP (deep_bisim4control agent/bisim_agent.py)."""
    return (0.5 * ((mu - target) / sigma).pow(2) + sigma.log()).mean()
