"""The SAC backbone: its target and losses by hand, the update cadences, the burst, objectives on it, runs."""

import copy
import csv
import dataclasses
import math

import pytest
import torch
import torch.nn.functional as F

from srl.agents import SACAgent, make_agent
from srl.agents.objectives.base import Encoded
from srl.config import load_config
from srl.data.replay import Batch
from srl.errors import UserError
from srl.training.trainer import Trainer

SMALL = ["backbone=sac", "hidden_dim=32", "task=gym/sparse_pendulum"]


def sac_agent(overrides=(), seed=0, obs_dim=3):
    torch.manual_seed(seed)
    return make_agent(load_config(SMALL + list(overrides)), (obs_dim,), torch.float32, 1, "cpu")


def batch(size=16, obs_dim=3, seed=1, window=0):
    g = torch.Generator().manual_seed(seed)
    b = Batch(obs=torch.randn(size, obs_dim, generator=g), action=torch.rand(size, 1, generator=g) * 2 - 1,
              reward=torch.rand(size, 1, generator=g), discount=torch.full((size, 1), 0.99),
              next_obs=torch.randn(size, obs_dim, generator=g))
    if window:
        b.window_obs = torch.randn(size, window, obs_dim, generator=g)
        b.window_action = torch.rand(size, window, 1, generator=g) * 2 - 1
        b.window_reward = torch.rand(size, window, generator=g)
        b.window_mask = torch.ones(size, window)
    return b


def test_the_preset_and_the_networks():
    agent = sac_agent()
    assert isinstance(agent, SACAgent) and not agent.augment
    cfg = load_config(SMALL)
    assert (cfg.lr, cfg.nstep, cfg.update_every_steps, cfg.critic_target_tau) == (1e-3, 1, 1, 0.005)
    # Kemertas' MLP encoder: Linear-LeakyReLU x 2, Linear, 50-d; one encoder for actor and critic.
    kinds = [type(m).__name__ for m in agent.encoder.head]
    assert kinds == ["Linear", "LeakyReLU", "Linear", "LeakyReLU", "Linear"] and agent.encoder.repr_dim == 50
    assert agent.alpha.item() == pytest.approx(0.01)
    with pytest.raises(UserError, match="agent=drm runs on the drqv2 backbone only"):
        load_config(SMALL + ["agent=drm"])


def test_the_critic_target_and_loss_by_hand():
    agent = sac_agent()
    twin = copy.deepcopy(agent)
    b = batch()
    torch.manual_seed(3)
    metrics = agent.update(copy.deepcopy(b), 5000)
    torch.manual_seed(3)
    with torch.no_grad():
        dist = twin.actor(twin.encoder(b.next_obs))
        noise = torch.randn_like(dist.mean)  # the draw rsample makes
        u = dist.mean + noise * dist.log_std.exp()
        next_action = torch.tanh(u)
        log_prob = dist.log_prob_of_pre_squash(u) - math.log(2.0)  # the pendulum's torque scale, as Kemertas et al.'s code
        q1t, q2t = twin.critic_target(twin.encoder_target(b.next_obs), next_action)
        target = b.reward + b.discount * (torch.min(q1t, q2t) - 0.01 * log_prob)
        q1, q2 = twin.critic(twin.encoder(b.obs), b.action)
        loss = ((q1 - target) ** 2).mean() + ((q2 - target) ** 2).mean()
    assert metrics["critic_target_q"].item() == pytest.approx(target.mean().item(), rel=1e-5)
    assert metrics["critic_loss"].item() == pytest.approx(loss.item(), rel=1e-5)


def test_actor_temperature_and_targets_step_every_second_update():
    agent = sac_agent()
    params = lambda m: [p.detach().clone() for p in m.parameters()]  # noqa: E731
    actor0, target0, enc_target0, critic0 = (params(m) for m in
                                             (agent.actor, agent.critic_target, agent.encoder_target, agent.critic))
    alpha0 = agent.alpha.item()
    metrics = agent.update(batch(seed=1), 5000)  # update 0: actor, temperature and targets move
    assert "actor_loss" in metrics and agent.alpha.item() != alpha0
    assert all(not torch.equal(a, b) for a, b in zip(actor0, params(agent.actor)))
    critic1 = params(agent.critic)
    for before, after, online in zip(target0, params(agent.critic_target), critic1):
        torch.testing.assert_close(after, before + 0.005 * (online - before))
    assert all(not torch.equal(a, b) for a, b in zip(enc_target0, params(agent.encoder_target)))
    actor1, target1 = params(agent.actor), params(agent.critic_target)
    metrics = agent.update(batch(seed=2), 5001)  # update 1: the critic only
    assert "actor_loss" not in metrics
    assert all(torch.equal(a, b) for a, b in zip(actor1, params(agent.actor)))
    assert all(torch.equal(a, b) for a, b in zip(target1, params(agent.critic_target)))
    assert all(not torch.equal(a, b) for a, b in zip(critic1, params(agent.critic)))
    assert all(not torch.equal(a, b) for a, b in zip(critic0, critic1))  # and it moved at update 0 too


def test_the_burst_of_updates_after_the_seed_phase():
    agent = sac_agent()
    assert [agent.updates_at(s, 1000, 1) for s in (999, 1000, 1001)] == [0, 1000, 1]
    assert sac_agent(["sac.burst=false"]).updates_at(1000, 1000, 1) == 1


def test_the_actor_and_temperature_losses_by_hand():
    """L_pi = mean(sg(alpha) log pi(a|z) - min Q(z, a)), L_alpha = mean(alpha (-sg log pi - H)), H = -|A|, with
    a = tanh(u), u = mu + sigma xi, and log pi of the pendulum's torque (scale 2) with their capped correction."""
    agent = sac_agent(["sac.init_temperature=0.3"])
    twin = copy.deepcopy(agent)
    z = agent.encoder(batch().obs).detach()
    torch.manual_seed(9)
    metrics = agent.update_actor_and_alpha(z)
    torch.manual_seed(9)
    with torch.no_grad():
        dist = twin.actor(z)
        xi = torch.randn_like(dist.mean)
        mean, log_std = dist.mean.double(), dist.log_std.double()
        u = mean + xi.double() * log_std.exp()
        gaussian = -0.5 * xi.double() ** 2 - log_std - 0.5 * math.log(2 * math.pi)
        log_pi = (gaussian - torch.log(torch.relu(1 - torch.tanh(u) ** 2) + 1e-6) - math.log(2.0)).sum(-1)
        q1, q2 = twin.critic(z, torch.tanh(u).float())
        actor_loss = (0.3 * log_pi - torch.minimum(q1, q2).double()[:, 0]).mean()
        alpha_loss = (0.3 * (-log_pi + 1.0)).mean()
    assert metrics["actor_logprob"].item() == pytest.approx(log_pi.mean().item(), rel=1e-5)
    assert metrics["actor_loss"].item() == pytest.approx(actor_loss.item(), rel=1e-5)
    assert metrics["alpha_loss"].item() == pytest.approx(alpha_loss.item(), rel=1e-5)
    # alpha's gradient is mean(-log pi - H): the temperature moved against its sign
    assert (agent.alpha.item() - 0.3) * (-log_pi.mean().item() + 1.0) < 0


def test_the_temperature_moves_towards_the_target_entropy():
    agent = sac_agent(["sac.init_temperature=1.0"])
    # log pi > -H_target = 1 (a narrow policy) raises alpha; a wide one lowers it.
    with torch.no_grad():
        agent.actor.policy[-1].bias[1] = -5.0  # log std at its floor: a narrow policy
    before = agent.alpha.item()
    agent.update_actor_and_alpha(agent.encoder(batch().obs).detach())
    assert agent.alpha.item() > before
    # A wide one, a = 2 tanh(u), u ~ N(0, 1): log pi(a) = log N(u) - log(1 - tanh(u)^2) - log 2 lies below -0.9
    # for every u, under 1 = -H_target, so alpha falls.
    wide = sac_agent(["sac.init_temperature=1.0"])
    with torch.no_grad():
        last = wide.actor.policy[-1]
        last.weight.zero_()
        last.bias.copy_(torch.tensor([0.0, math.atanh(2 / 3)]))  # log std = -10 + 6 (2/3 + 1) = 0
    z = wide.encoder(batch().obs).detach()
    assert wide.actor(z).log_std.abs().max().item() < 1e-6
    wide.update_actor_and_alpha(z)
    assert wide.alpha.item() < before


def sac_update_by_hand(twin, b, step_count):
    """The encoder's steps of one SAC update with an objective, written out (the module docstring of sac.py): the
    critic's loss on E(s_t), with the objective's summed into its backward (srl), or the objective's own step on
    the stepped encoder by its own Adam after it (dbc, kemertas). Returns the objective's metrics."""
    with torch.no_grad():
        next_action, next_log_prob = twin.sample(twin.encoder(b.next_obs))  # the critic's draw, the first
        q1t, q2t = twin.critic_target(twin.encoder_target(b.next_obs), next_action)
        target = b.reward + b.discount * (torch.min(q1t, q2t) - twin.alpha * next_log_prob)
    z = twin.encoder(b.obs)
    q1, q2 = twin.critic(z, b.action)
    critic = F.mse_loss(q1, target) + F.mse_loss(q2, target)
    objective = twin.objectives[0]
    # The objective's models read the pendulum's torque, a in [-2, 2] (sac.objective_action_scale), as theirs do.
    b = dataclasses.replace(b, action=2 * b.action,
                            window_action=None if b.window_action is None else 2 * b.window_action)

    def step(optimizers, loss):
        for adam in optimizers:
            adam.zero_grad(set_to_none=True)
        loss.backward()
        for adam in optimizers:
            adam.step()

    def objective_loss(z):
        """The objective's loss plus the inverse dynamics of extras.* (on for kemertas on the pendulum)."""
        loss, metrics = objective.loss(twin, Encoded(h=z, trunk=z, pre_tanh=z), b, step_count)
        inverse, inverse_metrics = objective.extras_loss(twin, Encoded(h=z, trunk=z, pre_tanh=z), b)
        return (loss if inverse is None else loss + inverse), {**metrics, **inverse_metrics}

    if objective.encoder_step == "summed":
        loss, metrics = objective_loss(z)
        step([twin.encoder_opt, twin.critic_opt, twin.objective_opt], critic + loss)
    else:
        step([twin.encoder_opt, twin.critic_opt], critic)
        loss, metrics = objective_loss(twin.encoder(b.obs))
        step([twin.representation_opt, twin.objective_opt], loss)
    return metrics


@pytest.mark.parametrize("name,encoder_step", [("srl", "summed"), ("dbc", "after"), ("kemertas", "after")])
def test_every_objective_on_sac_steps_the_encoder_as_written_out(name, encoder_step):
    agent = sac_agent([f"agent={name}"])
    assert agent.encoder_step == encoder_step
    twin, b = copy.deepcopy(agent), batch(window=agent.window)
    before = [p.detach().clone() for p in agent.encoder.parameters()]
    torch.manual_seed(8)
    metrics = agent.update(copy.deepcopy(b), 5000)
    torch.manual_seed(8)
    by_hand = sac_update_by_hand(twin, b, 5000)
    loss_key = {"srl": "srl_loss", "dbc": "dbc_loss", "kemertas": "kemertas_loss"}[name]
    assert math.isfinite(metrics[loss_key].item())
    for key, value in by_hand.items():
        assert metrics[key].item() == pytest.approx(value.item(), rel=1e-5, abs=1e-7), key
    for (key, p), q in zip(agent.encoder.named_parameters(), twin.encoder.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-7, msg=key)
    for (key, p), q in zip(agent.objectives.named_parameters(), twin.objectives.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-7, msg=key)
    assert all(not torch.equal(a, p) for a, p in zip(before, agent.encoder.parameters()))


@pytest.mark.slow
def test_srl_on_sac_trains_on_a_gym_task_and_resumes_its_temperature(tmp_path):
    overrides = ["agent=srl", "backbone=sac", "task=gym/sparse_pendulum", f"runs_dir={tmp_path}", "batch_size=32",
                 "hidden_dim=32", "num_seed_frames=200", "num_train_frames=600", "eval_every_frames=300",
                 "num_eval_episodes=1", "noise_dims=2"]
    trainer = Trainer(load_config(overrides), quiet=True)
    run_dir = trainer.run()
    assert run_dir.parent.name == "srl_sac"
    with open(run_dir / "train.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # Burst: 200 updates at step 200, where the seed phase ends, then one at each of steps 201..599.
    assert [int(r["update"]) for r in rows] == [0, 200 + 199, 200 + 399]
    assert float(rows[-1]["srl_loss"]) >= 0 and float(rows[-1]["alpha"]) > 0
    restored = Trainer(load_config(overrides), quiet=True)
    restored._build()
    from srl.training import checkpoint

    restored._restore(checkpoint.load(run_dir / "checkpoint.pt"))
    assert restored.agent.alpha.item() == pytest.approx(trainer.agent.alpha.item())
    restored.train_envs.close()
    restored.eval_env.close()


@pytest.mark.slow
def test_dbc_on_sac_trains_from_pixels(tiny):
    run_dir = Trainer(load_config(tiny + ["agent=dbc", "backbone=sac", "num_train_frames=300", "hidden_dim=32"]),
                      quiet=True).run()
    assert run_dir.parent.name == "dbc_sac"
    with open(run_dir / "train.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # 50-step episodes; the seed phase is the first one. Its end brings a burst of 50 updates at step 50, then one
    # at each of steps 51..149.
    assert [int(r["step"]) for r in rows] == [50, 100, 150]
    assert [int(r["update"]) for r in rows] == [0, 50 + 49, 50 + 99]
    assert not rows[0]["dbc_loss"] and all(math.isfinite(float(r[k])) for r in rows[1:]
                                           for k in ("dbc_loss", "critic_loss", "dbc_transition_loss"))
    # The SAC encoder on pixels: DrQ-v2's convs over the 9 stacked channels, then Linear-LayerNorm to 16-d.
    from srl.training import checkpoint

    encoder = checkpoint.load(run_dir / "checkpoint.pt")["agent"]["encoder"]
    assert encoder["convs.convnet.0.weight"].shape == (32, 9, 3, 3)
    size = int(dict(key.split("=", 1) for key in tiny)["image_size"])
    side = (size - 3) // 2 + 1 - 3 * 2  # a stride-2 conv, then three stride-1 ones
    assert encoder["head.0.weight"].shape == (16, 32 * side * side) and encoder["head.1.weight"].shape == (16,)
