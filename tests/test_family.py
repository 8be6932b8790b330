"""MICo, SimSR, RAP and DeepMDP: each loss against a hand computation (numpy, from the latents the objective
reads), where the gradients go, and the target encoder's copies and EMA."""

import numpy as np
import pytest
import torch

from srl.agents import make_agent
from srl.config import load_config
from test_objectives import encode, has_grad, window_batch

STATES = (5,)
SMALL = ["hidden_dim=32", "feature_dim=6", "batch_size=8"]


def make(agent, overrides=(), backbone="drqv2"):
    torch.manual_seed(0)
    cfg = load_config([f"agent={agent}", f"backbone={backbone}", *SMALL, *overrides])
    return make_agent(cfg, STATES, torch.float32, 3, "cpu")


def batch(size=8):
    return window_batch(size=size, window=1, obs_shape=STATES, dtype=torch.float32)


def huber(x):
    return np.where(np.abs(x) < 1, 0.5 * x**2, np.abs(x) - 0.5)


def pairs(x, y=None):
    """Every ordered pair (i, j), row i * B + j, written out by loops (the objectives use repeat/interleave)."""
    y = x if y is None else y
    return (np.stack([x[i] for i in range(len(x)) for _ in range(len(y))]),
            np.stack([y[j] for _ in range(len(x)) for j in range(len(y))]))


def angle(x, y):
    cos = (x * y).sum(-1) / (np.linalg.norm(x, axis=-1) * np.linalg.norm(y, axis=-1))
    return np.arccos(np.clip(cos, -1, 1))


def numpy(t):
    return t.detach().double().numpy()


def test_the_family_defaults_follow_their_codes():
    cfg = load_config(["agent=mico"])
    assert (cfg.mico.coef, cfg.mico.beta, cfg.mico.norm_weight, cfg.mico.pairs, cfg.mico.encoder_step) == (
        0.5, 0.1, 0.5, "all", "summed")
    cfg = load_config(["agent=rap"])
    assert (cfg.rap.beta, cfg.rap.model_coef, cfg.rap.state_reward_coef, cfg.rap.encoder_step) == (
        1e-6, 1e-4, 0.5, "after")
    assert load_config(["agent=simsr"]).simsr.encoder_step == "after"
    assert load_config(["agent=deepmdp"]).deepmdp.model == "probabilistic"
    for name in ("mico", "simsr", "rap", "deepmdp"):
        agent = make(name)
        assert (agent.window, agent.window_obs) == (1, 1)


@pytest.mark.parametrize("pairing", ["all", "permutation", "online"])
def test_mico_loss_by_hand(pairing):
    agent = make("mico", ["mico.target_current=false"] if pairing == "online" else [f"mico.pairs={pairing}"])
    objective, data = agent.objectives[0], batch()
    with torch.no_grad():  # a target apart from the online encoder, so that the two sides differ
        for p in objective.target.parameters():
            p.add_(0.3 * torch.randn_like(p))
    torch.manual_seed(5)
    loss, metrics = objective.loss(agent, encode(agent, data), data, 10_000)
    z = numpy(objective.latent(encode(agent, data)))
    z_bar = numpy(objective.target(agent, data.obs, augment=False))  # after the EMA step the loss made
    if pairing == "online":  # the current states' side is sg of the online latent; the next states keep the target
        z_bar, pairing = z, "all"
    nxt = numpy(objective.target(agent, data.window_obs[:, 0]))
    r = numpy(data.window_reward[:, 0])

    def u(x, y):
        return 0.5 * ((x**2).sum(-1) + (y**2).sum(-1)) + 0.1 * angle(x, y)

    if pairing == "all":
        (z_i, z_j), (n_i, n_j), (r_i, r_j) = pairs(z, z_bar), pairs(nxt), pairs(r)
    else:
        torch.manual_seed(5)
        perm = torch.randperm(len(z)).numpy()
        z_i, z_j, n_i, n_j, r_i, r_j = z, z_bar[perm], nxt, nxt[perm], r, r[perm]
    target = np.abs(r_i - r_j) + 0.99 * u(n_i, n_j)
    expected = huber(u(z_i, z_j) - target).mean()
    assert loss.item() == pytest.approx(0.5 * expected, rel=1e-4)
    assert metrics["mico_target"].item() == pytest.approx(target.mean(), rel=1e-4)


def test_mico_target_is_a_slow_copy_on_drqv2_and_the_backbones_own_on_sac():
    agent = make("mico")
    objective, data = agent.objectives[0], batch()
    target = objective.target
    assert not any(p.requires_grad for p in target.parameters())
    assert any(k.startswith("0.target.encoder") for k in agent.objectives.state_dict())  # in checkpoints
    online = [p.detach().clone() for p in agent.encoder.parameters()]
    with torch.no_grad():
        for p in target.encoder.parameters():
            p.zero_()
    loss, _ = objective.loss(agent, encode(agent, data), data, 10_000)
    for moved, p in zip(target.encoder.parameters(), online):
        assert torch.allclose(moved, 0.01 * p)  # lerp from 0 towards the online weights by tau
    loss.backward()
    assert has_grad(agent.encoder) and not any(p.grad is not None for p in target.parameters())
    sac = make("mico", backbone="sac")
    assert sac.objectives[0].target.encoder is None  # it reads sac.encoder_target, moved by the backbone
    with torch.no_grad():
        for p in sac.encoder_target.parameters():
            p.mul_(0.5)
    data = batch()
    z_bar = sac.objectives[0].target(sac, data.obs, augment=False)
    assert torch.allclose(z_bar, sac.encoder_target(data.obs).float())


def test_simsr_loss_by_hand():
    agent = make("simsr")
    objective, data = agent.objectives[0], batch()
    torch.manual_seed(7)
    loss, metrics = objective.loss(agent, encode(agent, data), data, 10_000)
    torch.manual_seed(7)
    with torch.no_grad():
        z = objective.latent(encode(agent, data))
        z_bar = objective.target(agent, data.obs, augment=False)
        mu_bar, sigma_bar = objective.model(torch.nn.functional.normalize(z_bar, dim=-1), data.action)
        eps = torch.randn_like(sigma_bar)
        mu, sigma = objective.model(torch.nn.functional.normalize(z, dim=-1), data.action)
        nxt = objective.latent.frozen(agent, data.window_obs[:, 0])

    def unit(x):
        return x / np.linalg.norm(x, axis=-1, keepdims=True)

    def d(x, y):
        return 1 - (unit(x) * unit(y)).sum(-1)

    r_i, r_j = pairs(numpy(data.window_reward[:, 0]))
    predicted = numpy(mu_bar) + numpy(sigma_bar) * numpy(eps)
    target = np.abs(r_i - r_j) + 0.99 * d(*pairs(predicted))
    simsr = huber(d(*pairs(numpy(z))) - target).mean()
    sigma = numpy(sigma)
    nll = (0.5 * ((numpy(mu) - unit(numpy(nxt))) / sigma) ** 2 + np.log(sigma)).mean()
    assert metrics["simsr_loss"].item() == pytest.approx(simsr, rel=1e-4)
    assert metrics["simsr_model_loss"].item() == pytest.approx(nll, rel=1e-4)
    assert loss.item() == pytest.approx(simsr + nll, rel=1e-4)


def test_rap_loss_by_hand_and_its_state_reward_model_trains():
    agent = make("rap")
    objective, data = agent.objectives[0], batch()
    torch.manual_seed(3)
    loss, metrics = objective.loss(agent, encode(agent, data), data, 10_000)
    torch.manual_seed(3)
    perm = torch.randperm(8).numpy()
    with torch.no_grad():
        z = objective.latent(encode(agent, data))
        mu, sigma = (numpy(t) for t in objective.model(z, data.action))
        out = numpy(objective.state_reward(z))
        # the model losses' draws come after the pairing: the next latent (no shift on states), then the sample
        nxt = numpy(objective.latent.frozen(agent, data.window_obs[:, 0]))
        eps = torch.randn(mu.shape)
        sample = torch.from_numpy(mu).float() + torch.from_numpy(sigma).float() * eps
        decoded = numpy(objective.reward_decoder(sample))[:, 0]
        eps = numpy(eps)
    z, r = numpy(z), numpy(data.window_reward[:, 0])
    std = 1e-4 + (1 - 1e-4) / (1 + np.exp(-out[:, 1]))
    transition = np.sqrt((mu - mu[perm]) ** 2 + (sigma - sigma[perm]) ** 2).mean(-1)
    u = (z**2).sum(-1) + (z[perm] ** 2).sum(-1) + 1e-6 * angle(z, z[perm])
    gap = (r - r[perm]) ** 2 - std**2 - std[perm] ** 2
    rap = huber((u - 0.99 * transition) ** 2 - gap).mean()
    state_reward = 0.5 * (0.5 * ((out[:, 0] - r) / std) ** 2 + np.log(std)).mean()
    assert metrics["rap_loss"].item() == pytest.approx(rap, rel=1e-4)
    assert metrics["rap_state_reward_loss"].item() == pytest.approx(state_reward, rel=1e-4)
    model_nll = (0.5 * ((mu - nxt) / sigma) ** 2 + np.log(sigma)).mean()
    reward_decoder = ((decoded - r) ** 2).mean()
    assert metrics["rap_model_loss"].item() == pytest.approx(model_nll, rel=1e-4)
    assert metrics["rap_reward_loss"].item() == pytest.approx(reward_decoder, rel=1e-4)
    assert loss.item() == pytest.approx(0.5 * rap + 0.5 * state_reward + 1e-4 * (model_nll + reward_decoder), rel=1e-4)
    loss.backward()
    for module in (agent.encoder, objective.state_reward, objective.model, objective.reward_decoder):
        assert has_grad(module)


@pytest.mark.parametrize("overrides", [[], ["deepmdp.model=deterministic", "deepmdp.coef=0.3"]])
def test_deepmdp_losses_by_hand(overrides):
    agent = make("deepmdp", overrides)
    objective, data = agent.objectives[0], batch()
    coef, probabilistic = (0.3, False) if overrides else (1.0, True)
    assert objective.coef == coef and objective.model.probabilistic == probabilistic
    loss, metrics = objective.loss(agent, encode(agent, data), data, 10_000)
    with torch.no_grad():
        z = objective.latent(encode(agent, data))
        mu, sigma = (numpy(t) for t in objective.model(z, data.action))
        nxt = numpy(objective.latent.frozen(agent, data.window_obs[:, 0]))
        predicted = numpy(objective.reward_decoder(torch.cat([z, data.action], -1))[:, 0])
    if probabilistic:
        transition = (0.5 * ((mu - nxt) / sigma) ** 2 + np.log(sigma)).mean()
    else:  # sigma = 1: half the squared error, as DBC's deterministic model
        transition = 0.5 * ((mu - nxt) ** 2).mean()
    mse = ((predicted - numpy(data.window_reward[:, 0])) ** 2).mean()
    assert metrics["deepmdp_transition_loss"].item() == pytest.approx(transition, rel=1e-4)
    assert metrics["deepmdp_reward_loss"].item() == pytest.approx(mse, rel=1e-4)
    assert loss.item() == pytest.approx(coef * (transition + mse), rel=1e-4)
    loss.backward()
    assert has_grad(agent.encoder) and has_grad(objective.model) and not has_grad(agent.actor)
