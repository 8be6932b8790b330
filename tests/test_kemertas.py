"""Kemertas et al.'s objective: DBC generalised (weights, distances, the ball), the intrinsic reward, ID, runs."""

import csv

import numpy as np
import pytest
import torch

from srl.agents import DBCObjective, make_agent
from srl.agents.objectives.base import Encoded
from srl.bisim.metric import pair_permutation
from srl.config import load_config
from srl.data.replay import Batch
from srl.nets.actor_critic import pre_tanh
from srl.training.trainer import Trainer

SMALL = ["hidden_dim=32", "feature_dim=16", "obs=states", "frame_stack=1"]


def state_agent(overrides, obs_dim=5, seed=0):
    torch.manual_seed(seed)
    cfg = load_config(SMALL + ["task=dmc/cartpole_swingup", *overrides])
    return make_agent(cfg, (obs_dim,), torch.float32, 1, "cpu")


def state_batch(size=16, obs_dim=5, seed=1):
    g = torch.Generator().manual_seed(seed)
    return Batch(obs=torch.randn(size, obs_dim, generator=g), action=torch.rand(size, 1, generator=g) * 2 - 1,
                 reward=torch.rand(size, 1, generator=g), discount=torch.full((size, 1), 0.99),
                 next_obs=torch.randn(size, obs_dim, generator=g),
                 window_obs=torch.randn(size, 1, obs_dim, generator=g),
                 window_action=torch.rand(size, 1, 1, generator=g), window_reward=torch.rand(size, 1, generator=g),
                 window_mask=torch.ones(size, 1))


def test_with_dbcs_weights_and_the_l2_distance_the_bisimulation_loss_is_dbcs():
    kem = state_agent(["agent=kemertas", "kemertas.model=probabilistic", "kemertas.distance=l2"]).objectives[0]
    cfg = load_config(SMALL + ["agent=dbc", "dbc.model=probabilistic", "dbc.distance=l2"])
    dbc = DBCObjective(cfg, 5, 1)
    z, reward = torch.randn(16, 16), torch.rand(16, 1)
    mu, sigma = torch.randn(16, 16), torch.rand(16, 16) + 0.1
    perm = pair_permutation(16, generator=torch.Generator().manual_seed(0))
    assert kem.bisim_loss(z, reward, mu, sigma, perm)[0].item() == pytest.approx(
        dbc.bisim_loss(z, reward, mu, sigma, perm)[0].item())


@pytest.mark.parametrize("distance", ["l2", "l1", "huber_elementwise"])
def test_their_bisimulation_loss_with_their_weights_by_hand(distance):
    """mean (d(z_i, z_j) - c_R rho(r_i - r_j) - c_T W(P_i, P_j))^2 with c_R = 2, c_T = 0.5, written out in numpy:
    W2 of the Gaussians for l2, its L1 form for l1, and their per-dimension smooth-L1 for huber_elementwise."""
    kem = state_agent(["agent=kemertas", "kemertas.model=probabilistic", f"kemertas.distance={distance}",
                       "kemertas.c_r=2.0", "kemertas.c_t=0.5"]).objectives[0]
    g = torch.Generator().manual_seed(3)
    z, reward = torch.randn(16, 16, generator=g), torch.rand(16, 1, generator=g) * 3
    mu, sigma = torch.randn(16, 16, generator=g), torch.rand(16, 16, generator=g) + 0.1
    perm = pair_permutation(16, generator=torch.Generator().manual_seed(0))
    loss = kem.bisim_loss(z, reward, mu, sigma, perm)[0].item()

    z, r, mu, sigma = (t.double().numpy() for t in (z, reward, mu, sigma))
    j = perm.numpy()
    huber = lambda x: np.where(np.abs(x) < 1, 0.5 * x**2, np.abs(x) - 0.5)  # noqa: E731
    if distance == "l2":
        d = np.sqrt(((z - z[j]) ** 2).sum(-1))
        w = np.sqrt(((mu - mu[j]) ** 2).sum(-1) + ((sigma - sigma[j]) ** 2).sum(-1))
        target = 2.0 * np.abs(r - r[j])[:, 0] + 0.5 * w
    elif distance == "l1":
        d = np.abs(z - z[j]).sum(-1)
        w = np.sqrt(np.abs(mu - mu[j]).sum(-1) ** 2 + np.abs(sigma - sigma[j]).sum(-1) ** 2)
        target = 2.0 * np.abs(r - r[j])[:, 0] + 0.5 * w
    else:  # per dimension, the reward's smooth-L1 broadcast over the dimensions
        d = huber(z - z[j])
        target = 2.0 * huber(r - r[j]) + 0.5 * (huber(mu - mu[j]) + huber(sigma - sigma[j]))
    assert np.abs(r - r[j]).max() > 1  # both branches of the smooth-L1 are met
    assert loss == pytest.approx(((d - target) ** 2).mean(), rel=1e-5)


@pytest.mark.parametrize("model", ["deterministic", "probabilistic"])
def test_their_huber_transition_distance(model):
    kem = state_agent(["agent=kemertas", f"kemertas.model={model}"]).objectives[0]
    mu, sigma = torch.randn(8, 16), torch.rand(8, 16)
    perm = pair_permutation(8, generator=torch.Generator().manual_seed(1))
    huber = lambda x, y: torch.where((x - y).abs() < 1, 0.5 * (x - y) ** 2, (x - y).abs() - 0.5)  # noqa: E731
    expected = huber(mu, mu[perm]) + (huber(sigma, sigma[perm]) if model == "probabilistic" else 0)
    torch.testing.assert_close(kem.transition_distance(mu, sigma, perm), expected)


def test_inverse_dynamics_has_its_own_adam_setting():
    agent = state_agent(["agent=kemertas", "extras.id_weight=1.0"])
    groups = agent.objective_opt.param_groups
    inverse = set(agent.objectives[0].inverse.parameters())
    (own,) = [g for g in groups if set(g["params"]) == inverse]
    assert own["lr"] == 1e-4 and own["weight_decay"] == 1e-5
    assert all(g["lr"] == 1e-4 and g["weight_decay"] == 0 for g in groups if g is not own)  # cfg.lr 1e-4 here


def test_on_sac_the_encoder_itself_is_normed():
    torch.manual_seed(0)
    cfg = load_config(["agent=kemertas", "backbone=sac", "task=gym/continuous_cartpole", "kemertas.c_t=0.9"])
    agent = make_agent(cfg, (4,), torch.float32, 1, "cpu")
    z = agent.encoder(torch.randn(256, 4) * 1e3)
    assert z.norm(dim=-1).max() <= 5.0 + 1e-4 and z.norm(dim=-1).max() > 4.9  # what critic and actor read
    plain = make_agent(load_config(["agent=srl", "backbone=sac", "task=gym/continuous_cartpole"]), (4,),
                       torch.float32, 1, "cpu")
    assert plain.encoder.max_norm is None


def test_the_target_weights_c_r_and_c_t_and_the_l1_transition_distance():
    kem = state_agent(["agent=kemertas", "kemertas.distance=l1", "kemertas.c_r=2.0", "kemertas.c_t=0.5"]).objectives[0]
    z, reward = torch.randn(8, 16), torch.rand(8, 1)
    mu, sigma = torch.randn(8, 16), torch.rand(8, 16)
    perm = pair_permutation(8, generator=torch.Generator().manual_seed(3))
    loss, metrics = kem.bisim_loss(z, reward, mu, sigma, perm)
    d_r = (reward - reward[perm]).abs().squeeze(-1)
    d_p = ((mu - mu[perm]).abs().sum(-1) ** 2 + (sigma - sigma[perm]).abs().sum(-1) ** 2).sqrt()
    target = 2.0 * d_r + 0.5 * d_p
    torch.testing.assert_close(metrics["bisim_target"], target.mean())
    torch.testing.assert_close(loss, ((z - z[perm]).abs().sum(-1) - target).pow(2).mean())


def test_the_norm_constraint_projects_embeddings_and_predicted_means():
    # c_R = 1, c_T = 0.9: M = 5, inside what the raw encoder output reaches.
    agent = state_agent(["agent=kemertas", "kemertas.max_norm=true", "kemertas.c_t=0.9", "kemertas.latent=encoder"])
    kem = agent.objectives[0]
    assert kem.radius == pytest.approx(5.0)
    h = agent.encoder(torch.randn(64, 5) * 50)
    assert h.norm(dim=-1).max() > 5.0
    z = kem.embed(Encoded(h=h, trunk=agent.critic.trunk(h), pre_tanh=pre_tanh(agent.critic.trunk, h)))
    assert z.norm(dim=-1).max() <= 5.0 + 1e-4
    inside = h.norm(dim=-1) <= 5.0
    torch.testing.assert_close(z[inside], h[inside].float())
    mu, _ = kem.predict(z, torch.rand(64, 1))
    assert mu.norm(dim=-1).max() <= 5.0 + 1e-4
    with pytest.raises(Exception, match="kemertas.c_t=1.0 must lie in"):
        load_config(SMALL + ["agent=kemertas", "kemertas.c_t=1.0"])


def test_the_intrinsic_reward_by_hand():
    agent = state_agent(["agent=kemertas", "extras.ir_weight=2.0", "extras.ir_max=0.1"])
    kem = agent.objectives[0]
    assert agent.gives_reward_bonus
    obs, next_obs = np.random.default_rng(0).normal(size=(2, 5)).astype(np.float32)
    action = np.array([0.3], np.float32)
    with torch.no_grad():
        z = pre_tanh(agent.critic.trunk, agent.encoder(torch.as_tensor(obs)[None]))
        next_z = pre_tanh(agent.critic.trunk, agent.encoder(torch.as_tensor(next_obs)[None]))
        mu = kem.model(z, torch.as_tensor(action)[None])[0]
        by_hand = 2.0 * 0.5 * min(float((mu - next_z).pow(2).mean()), 0.1)  # their order: clip, then halve
    assert agent.reward_bonus(obs, action, next_obs) == pytest.approx(by_hand, rel=1e-5)
    assert not state_agent(["agent=kemertas"]).gives_reward_bonus  # off by default


def test_inverse_dynamics_joins_the_loss_and_trains_the_encoder_through_both_latents():
    with_id = state_agent(["agent=kemertas", "extras.id_weight=3.0"])
    without = state_agent(["agent=kemertas"])
    batch = state_batch()
    encoded = lambda agent: Encoded(h=(h := agent.encoder(batch.obs)), trunk=agent.critic.trunk(h),  # noqa: E731
                                    pre_tanh=pre_tanh(agent.critic.trunk, h))
    torch.manual_seed(4)
    metrics = {}
    loss_id = with_id.objective_loss(encoded(with_id), batch, 0, metrics)
    torch.manual_seed(4)
    loss_plain = without.objective_loss(encoded(without), batch, 0, {})
    assert (loss_id - loss_plain).item() == pytest.approx(3.0 * metrics["inverse_loss"].item(), rel=1e-5)
    inverse = with_id.objectives[0].inverse
    z = pre_tanh(with_id.critic.trunk, with_id.encoder(batch.obs))
    next_z = pre_tanh(with_id.critic.trunk, with_id.encoder(batch.window_obs[:, 0]))
    torch.testing.assert_close(metrics["inverse_loss"], inverse.loss(z, next_z, batch.action).detach())


@pytest.mark.slow
def test_kemertas_trains_on_a_gym_task_with_its_bonus_in_the_stored_rewards(tmp_path):
    cfg = load_config(["agent=kemertas", "task=gym/continuous_cartpole", f"runs_dir={tmp_path}", "batch_size=32",
                       "hidden_dim=32", "feature_dim=16", "num_seed_frames=200", "num_train_frames=600",
                       "eval_every_frames=300", "num_eval_episodes=1", "replay_buffer_size=1000"])
    trainer = Trainer(cfg, quiet=True)
    run_dir = trainer.run()
    with open(run_dir / "train.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    bonuses = [float(r["episode_bonus"]) for r in rows]
    assert all(0 < b <= 2.0 * 0.1 / 2 * float(r["episode_length"]) for b, r in zip(bonuses, rows))  # w r_max / 2 a step
    stored = trainer.buffer.reward[1:trainer.buffer.num_written]
    assert (stored > 0).float().mean() > 0.9 and float(stored.max()) <= 1.0 + 0.1 + 1e-6  # sparse 0/1 plus bonus
    assert float(rows[-1]["inverse_loss"]) > 0


@pytest.mark.slow
def test_kemertas_trains_a_few_hundred_frames_from_pixels(tiny):
    trainer = Trainer(load_config(tiny + ["agent=kemertas", "num_train_frames=300", "extras.ir_weight=1.0",
                                          "extras.id_weight=1.0", "kemertas.max_norm=true"]), quiet=True)
    run_dir = trainer.run()
    with open(run_dir / "train.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == [50, 100, 150]
    # The bonus joins the stored rewards and not the logged return: the buffer holds, over the three whole
    # episodes, the returns plus the bonuses (each step's bonus in (0, ir_weight * ir_max / 2 = 0.05]).
    stored = trainer.buffer.reward[:trainer.buffer.num_written].double().sum().item()
    logged = sum(float(r["episode_reward"]) + float(r["episode_bonus"]) for r in rows)
    assert trainer.buffer.num_written == 3 * 51 and stored == pytest.approx(logged, rel=1e-5)
    assert all(0 < float(r["episode_bonus"]) <= 0.05 * 50 for r in rows)
    last = rows[-1]
    assert float(last["kemertas_loss"]) >= 0 and float(last["inverse_loss"]) > 0
    assert 0.0 <= float(last["kemertas_outside_ball"]) <= 1.0
