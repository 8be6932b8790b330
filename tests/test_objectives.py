"""SRL and DBC as objectives on the backbone: their losses by hand, where their gradients go, their switches."""

import copy
import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from srl.agents import DBCObjective, Encoded, SRLObjective, make_agent
from srl.bisim.metric import pair_permutation, w2_diagonal_gaussian, weak_bisim_target
from srl.config import load_config
from srl.data.replay import Batch
from srl.nets.actor_critic import trunk_forward

SMALL = ["hidden_dim=32", "feature_dim=16", "batch_size=16"]
OBS_SHAPE, ACTIONS = (9, 84, 84), 3


def make(agent, overrides=(), obs_shape=OBS_SHAPE, dtype=torch.uint8, seed=0):
    torch.manual_seed(seed)
    cfg = load_config([f"agent={agent}", *SMALL, *overrides])
    return make_agent(cfg, obs_shape, dtype, ACTIONS, "cpu")


def window_batch(size=16, window=2, obs_shape=OBS_SHAPE, dtype=torch.uint8, seed=1, valid=None):
    g = torch.Generator().manual_seed(seed)

    def obs(*lead):
        if dtype == torch.uint8:
            return torch.randint(0, 256, (*lead, *obs_shape), dtype=torch.uint8, generator=g)
        return torch.randn((*lead, *obs_shape), generator=g)

    mask = torch.ones(size, window) if valid is None else (torch.arange(window)[None] < valid[:, None]).float()
    return Batch(obs=obs(size), action=torch.rand(size, ACTIONS, generator=g) * 2 - 1,
                 reward=torch.rand(size, 1, generator=g), discount=torch.full((size, 1), 0.99 ** 3),
                 next_obs=obs(size), window_obs=obs(size, 1),
                 window_action=(torch.rand(size, window, ACTIONS, generator=g) * 2 - 1) * mask[..., None],
                 window_reward=torch.rand(size, window, generator=g) * mask, window_mask=mask)


def encode(agent, batch):
    h = agent.encoder(batch.obs)
    pre_tanh, z = trunk_forward(agent.critic.trunk, h)
    return Encoded(h=h, trunk=z, pre_tanh=pre_tanh)


def grads(module):
    return {name: p.grad for name, p in module.named_parameters()}


def has_grad(module):
    return any(p.grad is not None and p.grad.abs().sum() > 0 for p in module.parameters())


# --- SRL ---

def test_srl_defaults_are_table_3():
    cfg = load_config(["agent=srl"])
    assert (cfg.srl.T, cfg.srl.mu_c, cfg.srl.c1, cfg.srl.coef, cfg.replay_buffer_size) == (2, 0.5, 0.1, 1.0, 200_000)
    assert (cfg.srl.latent, cfg.srl.distance, cfg.srl.target, cfg.srl.eps_mode) == ("trunk", "l2", "unrolled", "joint")
    agent = make("srl")
    assert (agent.window, agent.window_obs) == (2, 1)


def test_srl_loss_is_the_squared_gap_between_latent_distance_and_the_weak_target():
    agent = make("srl")
    objective, batch = agent.objectives[0], window_batch()
    encoded = encode(agent, batch)
    z = encoded.trunk
    perm = pair_permutation(16, generator=torch.Generator().manual_seed(3))
    torch.manual_seed(11)
    loss, metrics = objective.bisim_loss(z, perm, batch)
    torch.manual_seed(11)
    target = weak_bisim_target(z.detach(), batch.window_action, perm, objective.predict, objective.noise, 0.99, 0.5)
    by_hand = ((z - z[perm]).pow(2).sum(-1).sqrt() - target.value).pow(2).mean()
    assert loss.item() == pytest.approx(by_hand.item(), rel=1e-5)
    assert metrics["latent_distance"].item() == pytest.approx((z - z[perm]).norm(dim=-1).mean().item(), rel=1e-5)
    assert metrics["bisim_target"].item() == pytest.approx(target.value.mean().item(), rel=1e-5)


def test_srl_with_one_step_is_dbc_with_the_margin_for_the_reward_difference():
    srl = make("srl", ["srl.T=1"]).objectives[0]
    dbc = make("dbc", ["dbc.distance=l2", "dbc.model=deterministic"]).objectives[0]
    dbc.model.load_state_dict(srl.model.state_dict())
    z, actions = torch.randn(16, 16), torch.rand(16, 1, ACTIONS)
    perm = pair_permutation(16, generator=torch.Generator().manual_seed(0))
    torch.manual_seed(2)
    target = weak_bisim_target(z, actions, perm, srl.predict, srl.margin_std, 0.99, 0.5)
    mu, sigma = dbc.model(z, actions[:, 0])
    dbc_target = target.margin + 0.99 * dbc.transition_distance(mu, sigma, perm)
    assert torch.allclose(target.value, dbc_target, atol=1e-5)


@pytest.mark.parametrize("latent", ["trunk", "head", "encoder"])
def test_srl_loss_trains_encoder_latent_and_f_theta_only(latent):
    agent = make("srl", [f"srl.latent={latent}"])
    objective, batch = agent.objectives[0], window_batch()
    z = objective.latent(encode(agent, batch))
    loss, _ = objective.bisim_loss(z, pair_permutation(16), batch)
    loss.backward()
    assert has_grad(agent.encoder) and has_grad(objective.noise)
    assert not has_grad(objective.model) and not has_grad(agent.actor)
    assert not has_grad(agent.critic.q1) and not has_grad(agent.critic.q2)
    assert has_grad(agent.critic.trunk) == (latent == "trunk")
    if latent == "head":
        assert has_grad(objective.latent.head)


def test_the_latent_model_loss_trains_the_latent_model_alone():
    # The whole objective with the SRL term switched off (and no noise network): what is left is L_psi.
    agent = make("srl", ["srl.coef=0", "srl.eps_mode=fixed"])
    objective, batch = agent.objectives[0], window_batch()
    loss, metrics = objective.loss(agent, encode(agent, batch), batch, 10_000)
    loss.backward()
    assert has_grad(objective.model)
    for module in (agent.encoder, agent.critic, agent.actor):
        assert not has_grad(module)
    assert metrics["model_error"].item() == pytest.approx(metrics["srl_model_loss"].item())  # deterministic: MSE


@pytest.mark.parametrize("model", ["deterministic", "probabilistic"])
def test_the_whole_srl_loss_is_its_weighted_term_plus_the_latent_models_by_hand(model):
    """L = srl.coef L_SRL + L_psi, with L_psi the model's squared error (deterministic) or its Gaussian NLL
    (probabilistic), each summed over the latent's dimensions and averaged over the rows, on frozen latents."""
    agent = make("srl", ["srl.coef=0.3", "srl.eps_mode=fixed", f"srl.model={model}", "srl.model_batch_size=0"],
                 obs_shape=(5,), dtype=torch.float32)
    objective, batch = agent.objectives[0], window_batch(obs_shape=(5,), dtype=torch.float32)
    encoded = encode(agent, batch)
    torch.manual_seed(3)
    loss, metrics = objective.loss(agent, encoded, batch, 10_000)

    torch.manual_seed(3)  # the same draws in the same order: the pairing, then whatever the target draws
    z = objective.latent(encoded)
    bisim, _ = objective.bisim_loss(z, pair_permutation(z.shape[0]), batch)
    with torch.no_grad():
        next_z = objective.latent.frozen(agent, batch.window_obs[:, 0]).double().numpy()
        mu, sigma = (t.double().numpy() for t in objective.model(z.detach(), batch.action))
    squared_error = model_loss = ((mu - next_z) ** 2).sum(-1).mean()
    if model == "probabilistic":
        model_loss = (0.5 * ((mu - next_z) / sigma) ** 2 + np.log(sigma)).sum(-1).mean()
        assert sigma.std() > 0 and abs(model_loss - squared_error) > 1e-3  # the NLL is another figure
    assert metrics["model_error"].item() == pytest.approx(squared_error, rel=1e-5)
    assert metrics["srl_model_loss"].item() == pytest.approx(model_loss, rel=1e-5)
    assert loss.item() == pytest.approx(0.3 * bisim.item() + model_loss, rel=1e-5)


def test_the_latent_model_learns_its_target_on_frozen_latents():
    agent = make("srl", ["srl.model_batch_size=0"], obs_shape=(5,), dtype=torch.float32)
    objective, batch = agent.objectives[0], window_batch(obs_shape=(5,), dtype=torch.float32)
    frozen = objective.latent(encode(agent, batch)).detach()
    optimizer = torch.optim.Adam(objective.model.parameters(), lr=1e-3)
    torch.manual_seed(0)  # the same shift of the next frames every step
    first = objective.model_loss(agent, frozen, batch)[0].item()
    for _ in range(200):
        torch.manual_seed(0)
        loss = objective.model_loss(agent, frozen, batch)[0]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert loss.item() < 0.05 * first


def test_the_latent_model_trains_on_at_most_model_batch_size_rows():
    agent = make("srl", ["srl.model_batch_size=4"])
    objective, batch = agent.objectives[0], window_batch()
    seen = []
    original = objective.latent.frozen
    objective.latent.frozen = lambda agent, obs: seen.append(obs.shape[0]) or original(agent, obs)
    objective.model_loss(agent, torch.randn(16, 16), batch)
    assert seen == [4]


def test_joint_mode_drives_f_theta_towards_zero():
    """In expectation (d - mu_c - xi f - gamma W)^2 = (d - mu_c - gamma W)^2 + f^2: the noise anneals itself away."""
    agent = make("srl")
    objective, batch = agent.objectives[0], window_batch()
    z = objective.latent(encode(agent, batch)).detach()
    optimizer = torch.optim.Adam(objective.noise.parameters(), lr=1e-3)
    levels = []
    for _ in range(150):
        loss, metrics = objective.bisim_loss(z, pair_permutation(16), batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        levels.append(metrics["f_theta"].item())
    assert levels[-1] < 0.3 * levels[0]


def test_fixed_mode_has_no_noise_network_and_the_given_std():
    objective = make("srl", ["srl.eps_mode=fixed", "srl.fixed_sigma=0.25"]).objectives[0]
    assert objective.noise is None
    assert objective.margin_std(torch.zeros(5, 16), torch.ones(5, 16)).tolist() == [0.25] * 5


def test_nll_mode_fits_f_theta_by_its_own_likelihood_not_through_the_target():
    agent = make("srl", ["srl.eps_mode=nll"])
    objective, batch = agent.objectives[0], window_batch()
    z = objective.latent(encode(agent, batch))
    loss, _ = objective.bisim_loss(z, pair_permutation(16), batch)
    loss.backward()
    assert not has_grad(objective.noise) and has_grad(agent.encoder)
    frozen, perm = z.detach(), pair_permutation(16)
    nll = objective.noise_nll(frozen, perm, batch)
    with torch.no_grad():
        mu, sigma = objective.predict(frozen, batch.action)
        residual = (frozen - frozen[perm]).norm(dim=-1) - 0.5 - 0.99 * (mu - mu[perm]).norm(dim=-1)
        f = objective.noise(frozen, frozen[perm])
    assert nll.item() == pytest.approx((f.log() + residual**2 / (2 * f**2)).mean().item(), rel=1e-4)
    nll.backward()
    assert has_grad(objective.noise)


def test_pairs_near_an_episode_end_get_a_shorter_target():
    agent = make("srl", ["srl.eps_mode=fixed", "srl.fixed_sigma=0"])
    objective = agent.objectives[0]
    valid = torch.tensor([1] + [2] * 15)
    batch = window_batch(valid=valid)
    z = torch.randn(16, 16)
    perm = torch.roll(torch.arange(16), 1)  # sample 0 pairs with 15, sample 1 with 0
    loss, _ = objective.bisim_loss(z, perm, batch)
    one = weak_bisim_target(z, batch.window_action[:, :1], perm, objective.predict, objective.margin_std, 0.99, 0.5)
    two = weak_bisim_target(z, batch.window_action, perm, objective.predict, objective.margin_std, 0.99, 0.5)
    expected = two.value.clone()
    expected[[0, 1]] = one.value[[0, 1]]
    by_hand = ((z - z[perm]).norm(dim=-1) - expected).pow(2).mean()
    assert loss.item() == pytest.approx(by_hand.item(), rel=1e-5)


def test_the_element_wise_distance_regresses_each_dimension_on_its_own_target():
    objective = make("srl", ["srl.T=1", "srl.distance=huber_elementwise", "srl.eps_mode=fixed",
                             "srl.fixed_sigma=0"]).objectives[0]
    z = torch.randn(16, 16)
    batch = window_batch(window=1)
    perm = torch.roll(torch.arange(16), 1)
    loss, _ = objective.bisim_loss(z, perm, batch)
    mu, sigma = objective.predict(z, batch.window_action[:, 0])
    target = 0.5 + 0.99 * ((mu - mu[perm]).pow(2) + (sigma - sigma[perm]).pow(2)).sqrt()  # (B, D), DBC's form
    assert loss.item() == pytest.approx((F.smooth_l1_loss(z, z[perm], reduction="none") - target).pow(2).mean().item(),
                                        rel=1e-5)


def cut(batch, window):
    """The batch's first ``window`` steps: what an agent of that window reads of it."""
    out = copy.deepcopy(batch)
    out.window_action, out.window_reward = out.window_action[:, :window], out.window_reward[:, :window]
    out.window_mask = out.window_mask[:, :window]
    return out


@pytest.mark.parametrize("overrides", [["srl.target=consecutive"], ["srl.target=mean_margin"],
                                       ["srl.target=margin_only"],
                                       ["srl.distance=l1"], ["srl.distance=huber_elementwise"],
                                       ["srl.model=probabilistic"], ["srl.T=3"]])
def test_every_switch_is_read_by_the_update(overrides):
    """The same weights, batch and draws with and without the switch: its SRL loss is another one (a switch the
    update ignored would give the default's, bit for bit). The targets and distances themselves are checked by
    hand in test_bisim_metric.py and above."""
    agent, default = make("srl", overrides), make("srl")
    assert agent.window == (3 if "srl.T=3" in overrides else 2)
    batch = window_batch(window=agent.window)
    metrics = {}
    for name, each in (("switched", agent), ("default", default)):
        torch.manual_seed(4)
        metrics[name] = each.update(cut(batch, each.window), 10_000)
    assert all(math.isfinite(v.item()) for v in metrics["switched"].values())
    assert metrics["switched"]["srl_loss"].item() != metrics["default"]["srl_loss"].item()
    assert torch.equal(metrics["switched"]["batch_reward"], metrics["default"]["batch_reward"])  # the same batch


def test_bf16_srl_losses_are_fp32_tensors_close_to_fp32s():
    fp32, bf16 = make("srl"), make("srl", ["precision=bf16"])
    batch = window_batch(window=fp32.window)
    metrics = {}
    for name, agent in (("fp32", fp32), ("bf16", bf16)):
        torch.manual_seed(4)
        metrics[name] = agent.update(copy.deepcopy(batch), 10_000)
    for key in ("srl_loss", "latent_distance", "bisim_target", "srl_model_loss", "critic_loss"):
        assert metrics["bf16"][key].dtype == torch.float32, key
        assert metrics["bf16"][key].item() == pytest.approx(metrics["fp32"][key].item(), rel=2e-2), key
    assert metrics["bf16"]["srl_loss"].item() != metrics["fp32"]["srl_loss"].item()  # the autocast is in force


# --- DBC ---

def test_dbc_defaults_follow_its_code():
    cfg = load_config(["agent=dbc"])
    assert (cfg.dbc.coef, cfg.dbc.distance, cfg.dbc.model, cfg.dbc.latent, cfg.dbc.encoder_step) == (
        0.5, "huber_elementwise", "probabilistic", "pretanh", "after")
    agent = make("dbc")
    assert (agent.window, agent.window_obs) == (1, 1)


def test_dbc_bisim_loss_by_hand_element_wise():
    objective = make("dbc").objectives[0]
    rng = np.random.default_rng(0)
    z, mu, sigma = rng.normal(size=(3, 4, 2)).astype(np.float32)
    sigma = np.abs(sigma) + 0.1
    reward = rng.uniform(size=(4, 1)).astype(np.float32)
    perm = np.array([2, 0, 3, 1])

    def huber(x):
        return np.where(np.abs(x) < 1, 0.5 * x**2, np.abs(x) - 0.5)

    d_z = huber(z - z[perm])
    target = huber(reward - reward[perm]) + 0.99 * np.sqrt((mu - mu[perm]) ** 2 + (sigma - sigma[perm]) ** 2)
    expected = ((d_z - target) ** 2).mean()
    loss, _ = objective.bisim_loss(*(torch.tensor(v) for v in (z, reward, mu, sigma, perm)))
    assert loss.item() == pytest.approx(float(expected), rel=1e-5)


def test_dbc_bisim_loss_by_hand_paper_form():
    objective = make("dbc", ["dbc.distance=l1"]).objectives[0]
    z = torch.tensor([[0.0, 0.0], [1.0, 2.0]])
    mu, sigma = torch.tensor([[0.0, 0.0], [3.0, 4.0]]), torch.tensor([[1.0, 1.0], [1.0, 1.0]])
    reward = torch.tensor([[1.0], [0.25]])
    loss, metrics = objective.bisim_loss(z, reward, mu, sigma, torch.tensor([1, 0]))
    assert loss.item() == pytest.approx((3.0 - (0.75 + 0.99 * 5.0)) ** 2)
    assert metrics["bisim_margin"].item() == pytest.approx(0.75)


def test_dbc_losses_train_encoder_model_and_decoder_and_use_the_immediate_reward():
    # Bisimulation term off: the transition and reward losses alone must still reach the encoder.
    agent = make("dbc", ["dbc.coef=0"])
    objective, batch = agent.objectives[0], window_batch(window=1)
    encoded = encode(agent, batch)
    loss, metrics = objective.loss(agent, encoded, batch, 10_000)
    loss.backward()
    for module in (agent.encoder, agent.critic.trunk, objective.model, objective.reward_decoder):
        assert has_grad(module)
    assert not has_grad(agent.actor) and not has_grad(agent.critic.q1)
    # The reward decoder regresses r_t (window_reward[:, 0]), not the n-step return. On states nothing is
    # augmented, so the sample of the predicted next latent is the loss's first random draw.
    agent = make("dbc", obs_shape=(5,), dtype=torch.float32)
    objective, batch = agent.objectives[0], window_batch(window=1, obs_shape=(5,), dtype=torch.float32)
    encoded = encode(agent, batch)
    twin = copy.deepcopy(objective)
    torch.manual_seed(0)
    mu, sigma = twin.model(encoded.pre_tanh.detach(), batch.action)  # DBC's latent: the trunk before its tanh
    predicted = mu + sigma * torch.randn_like(sigma)
    torch.manual_seed(0)
    _, again = objective.loss(agent, encode(agent, batch), batch, 10_000)
    expected = F.mse_loss(twin.reward_decoder(predicted), batch.window_reward[:, :1])
    assert again["dbc_reward_loss"].item() == pytest.approx(expected.item(), rel=1e-5)


def test_dbc_transition_loss_is_the_gaussian_nll_of_the_next_latent():
    agent = make("dbc")
    objective, batch = agent.objectives[0], window_batch(window=1)
    mu, sigma = torch.zeros(16, 16), torch.full((16, 16), 2.0)
    torch.manual_seed(4)
    loss, error = objective.transition_loss(agent, mu, sigma, batch)
    torch.manual_seed(4)
    next_z = objective.latent.frozen(agent, batch.window_obs[:, 0])
    assert loss.item() == pytest.approx((0.5 * (next_z / 2.0) ** 2 + math.log(2.0)).mean().item(), rel=1e-5)
    assert error.item() == pytest.approx(next_z.pow(2).sum(-1).mean().item(), rel=1e-5)


@pytest.mark.parametrize("model", ["probabilistic", "deterministic"])
def test_dbcs_whole_loss_is_half_its_bisimulation_term_plus_the_model_and_reward_losses(model):
    """L = dbc.coef L_bisim + L_T + L_R, dbc.coef = 0.5; deterministic: L_T = 1/2 mean (mu - z')^2 (sigma = 1) and
    the reward decoder reads mu itself. On states nothing is shifted, so the draws are the decoder's sample,
    then the pairing."""
    agent = make("dbc", [f"dbc.model={model}"], obs_shape=(5,), dtype=torch.float32)
    objective, batch = agent.objectives[0], window_batch(window=1, obs_shape=(5,), dtype=torch.float32)
    assert objective.coef == 0.5
    encoded = encode(agent, batch)
    torch.manual_seed(8)
    loss, metrics = objective.loss(agent, encoded, batch, 10_000)

    torch.manual_seed(8)
    z = objective.embed(encoded)
    with torch.no_grad():
        mu, sigma = objective.predict(z, batch.action)
        next_z = objective.latent.frozen(agent, batch.window_obs[:, 0])
        xi = torch.randn_like(sigma)
        perm = pair_permutation(z.shape[0])
        decoded = objective.reward_decoder(mu + sigma * xi).double().numpy()
    mu_, sigma_, next_ = (t.double().numpy() for t in (mu, sigma, next_z))
    if model == "probabilistic":
        transition = (0.5 * ((mu_ - next_) / sigma_) ** 2 + np.log(sigma_)).mean()
    else:
        assert not sigma_.any()  # no noise: the decoder reads the mean
        transition = 0.5 * ((mu_ - next_) ** 2).mean()
    reward = ((decoded - batch.window_reward[:, :1].double().numpy()) ** 2).mean()
    bisim, _ = objective.bisim_loss(z, batch.window_reward[:, :1], mu, sigma, perm)
    assert metrics["dbc_transition_loss"].item() == pytest.approx(transition, rel=1e-5)
    assert metrics["dbc_reward_loss"].item() == pytest.approx(reward, rel=1e-5)
    assert loss.item() == pytest.approx(0.5 * bisim.item() + transition + reward, rel=1e-5)


def test_on_state_observations_the_srl_loss_is_summed_with_the_critics():
    """States: the MLP encoder, no shift. SRL's default encoder step (summed): one backward of the critic's loss
    plus the objective's, on the one encoding, with the critic's target noise drawn first. (DBC's own step after
    the critic's, on states, is checked against a hand reference in test_fidelity.py.)"""
    agent = make("srl", obs_shape=(5,), dtype=torch.float32)
    assert agent.encoder_step == "summed" and not agent.augment
    twin, batch = copy.deepcopy(agent), window_batch(window=agent.window, obs_shape=(5,), dtype=torch.float32)
    torch.manual_seed(6)
    metrics = agent.update(copy.deepcopy(batch), 10_000)
    torch.manual_seed(6)
    encoded = encode(twin, batch)
    with torch.no_grad():
        next_h = twin.encoder(batch.next_obs)
    critic, _ = twin.critic_loss(encoded.trunk, batch.action, batch.reward, batch.discount, next_h, 10_000)
    objective, objective_metrics = twin.objectives[0].loss(twin, encoded, batch, 10_000)
    assert metrics["critic_loss"].item() == pytest.approx(critic.item(), rel=1e-6)
    for key, value in objective_metrics.items():
        assert metrics[key].item() == pytest.approx(value.item(), rel=1e-5, abs=1e-7), key
    (critic + objective).backward()
    for (name, p), q in zip(agent.encoder.named_parameters(), twin.encoder.parameters()):
        torch.testing.assert_close(p.grad, q.grad, rtol=1e-5, atol=1e-7, msg=name)
    for (name, p), q in zip(agent.objectives.named_parameters(), twin.objectives.parameters()):
        if q.grad is not None:
            torch.testing.assert_close(p.grad, q.grad, rtol=1e-5, atol=1e-7, msg=name)


def test_unknown_switch_values_are_one_sentence():
    from srl.errors import UserError

    with pytest.raises(UserError, match="srl.eps_mode=joints is not one of joint, fixed, nll"):
        load_config(["agent=srl", "srl.eps_mode=joints"])
    with pytest.raises(UserError, match="srl.T=0 must be at least 1"):
        load_config(["agent=srl", "srl.T=0"])
    with pytest.raises(UserError, match="unknown agent"):
        load_config(["agent=nope"])


@pytest.mark.parametrize("coef,idle", [(0.0, True), (1.0, False)])
def test_srl_coef_0_is_the_backbone_with_srls_networks_built_and_idle(coef, idle):
    """The control of the readings screen: with srl.coef=0 nothing of SRL's loss reaches encoder or critic trunk
    (its latent model still trains, on frozen latents), so the run pays SRL's cost without its effect."""
    agent = make("srl", [f"srl.coef={coef}"])
    batch = window_batch(window=agent.window)
    agent.objective_loss(encode(agent, batch), batch, 0, {}).backward()
    reached = [p.grad.abs().sum().item() if p.grad is not None else 0.0
               for p in [*agent.encoder.parameters(), *agent.critic.trunk.parameters()]]
    assert (max(reached) == 0.0) == idle
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.objectives[0].model.parameters())
