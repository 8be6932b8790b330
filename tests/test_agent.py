import copy

import numpy as np
import pytest
import torch

from srl.agents import DrQV2Agent, Objective
from srl.config import load_config
from srl.data.augment import random_shift
from srl.data.replay import Batch

SMALL = ["hidden_dim=32", "feature_dim=16"]


def make(overrides=(), objectives=(), obs_shape=(9, 84, 84), dtype=torch.uint8, seed=0):
    torch.manual_seed(seed)
    cfg = load_config(SMALL + list(overrides))
    return DrQV2Agent(obs_shape, dtype, 3, cfg, "cpu", objectives=objectives)


def random_batch(size=8, obs_shape=(9, 84, 84), dtype=torch.uint8, seed=1):
    g = torch.Generator().manual_seed(seed)
    if dtype == torch.uint8:
        obs = lambda: torch.randint(0, 256, (size, *obs_shape), dtype=torch.uint8, generator=g)  # noqa: E731
    else:
        obs = lambda: torch.randn((size, *obs_shape), generator=g)  # noqa: E731
    return Batch(obs=obs(), action=torch.rand(size, 3, generator=g) * 2 - 1, reward=torch.rand(size, 1, generator=g),
                 discount=torch.full((size, 1), 0.99 ** 3), next_obs=obs())


def params(module):
    return {name: p.detach().clone() for name, p in module.named_parameters()}


def test_one_update_changes_what_it_should_and_moves_the_target_by_ema():
    agent = make()
    before = {name: params(getattr(agent, name)) for name in ("encoder", "actor", "critic", "critic_target")}
    agent.update(random_batch(), step=10_000)
    for name in ("encoder", "actor", "critic"):
        after = params(getattr(agent, name))
        assert all(not torch.equal(before[name][k], after[k]) for k in after), f"{name} has a frozen parameter"
    critic = params(agent.critic)
    for key, target in params(agent.critic_target).items():
        expected = before["critic_target"][key] + 0.01 * (critic[key] - before["critic_target"][key])
        assert torch.allclose(target, expected, atol=1e-7), key


def test_the_encoder_is_trained_by_the_critic_loss_alone():
    agent = make()
    twin = copy.deepcopy(agent)
    batch = random_batch()
    torch.manual_seed(123)
    agent.update(copy.deepcopy(batch), step=10_000)
    # The same critic loss by hand, with the same random draws (the two shifts, then the target noise).
    torch.manual_seed(123)
    obs, next_obs = random_shift(batch.obs), random_shift(batch.next_obs)
    h = twin.encoder(obs)
    with torch.no_grad():
        next_h = twin.encoder(next_obs)
    loss, _ = twin.critic_loss(twin.critic.trunk(h), batch.action, batch.reward, batch.discount, next_h, 10_000)
    loss.backward()
    for (name, p), q in zip(agent.encoder.named_parameters(), twin.encoder.parameters()):
        assert torch.allclose(p.grad, q.grad, atol=1e-6), f"{name}: the encoder saw a gradient besides the critic's"


def drqv2_action(mean, std, clip, xi):
    """DrQ-v2's target and actor action by hand: the mean plus clipped noise, clamped inside [-1, 1]."""
    return (mean + (std * xi).clamp(-clip, clip)).clamp(-1 + 1e-6, 1 - 1e-6)


def test_the_critic_and_actor_losses_are_drqv2s_written_out_by_hand():
    agent = make(["stddev_clip=0.3"])
    with torch.no_grad():  # push the actor's means towards +-1, so that the clamp is exercised too
        agent.actor.policy[-1].weight.mul_(40)
    batch = random_batch()
    step, std = 0, agent.std(0)
    assert std == pytest.approx(1.0)  # the schedule's start, so that the 0.3 clip cuts most draws
    with torch.no_grad():
        h, next_h = agent.encoder(batch.obs), agent.encoder(batch.next_obs)
    z = agent.critic.trunk(h)

    torch.manual_seed(5)
    loss, metrics = agent.critic_loss(z, batch.action, batch.reward, batch.discount, next_h, step)
    torch.manual_seed(5)
    xi = torch.randn(batch.action.shape)
    with torch.no_grad():
        mean = agent.actor(next_h, std).mean
        next_action = drqv2_action(mean, std, 0.3, xi)
        assert ((std * xi).abs() > 0.3).float().mean() > 0.5 and (next_action.abs() >= 1 - 1e-6).any()
        t1, t2 = agent.critic_target(next_h, next_action)
        target = batch.reward + batch.discount * torch.minimum(t1, t2)
        q1, q2 = agent.critic(h, batch.action)
        expected = ((q1 - target) ** 2).mean() + ((q2 - target) ** 2).mean()
    assert loss.item() == pytest.approx(expected.item(), rel=1e-6)
    assert metrics["critic_target_q"].item() == pytest.approx(target.mean().item(), rel=1e-6)

    torch.manual_seed(6)
    actor_loss, _, action = agent.actor_loss(h, std)
    torch.manual_seed(6)
    xi = torch.randn(batch.action.shape)
    with torch.no_grad():
        hand_action = drqv2_action(agent.actor(h, std).mean, std, 0.3, xi)
        q1, q2 = agent.critic(h, hand_action)
    torch.testing.assert_close(action.detach(), hand_action)
    assert actor_loss.item() == pytest.approx(-torch.minimum(q1, q2).mean().item(), rel=1e-6)
    # the clamp passes the gradient straight through (DrQ-v2's TruncatedNormal), so the actor learns at the edges
    actor_loss.backward()
    assert agent.actor.policy[-1].weight.grad.abs().sum() > 0


def test_the_actor_update_leaves_encoder_and_critic_alone():
    agent = make()
    h = agent.encoder(random_batch().obs).detach()
    encoder, critic, actor = params(agent.encoder), params(agent.critic), params(agent.actor)
    agent.update_actor(h, step=10_000)
    assert all(torch.equal(v, params(agent.encoder)[k]) for k, v in encoder.items())
    assert all(torch.equal(v, params(agent.critic)[k]) for k, v in critic.items())
    assert any(not torch.equal(v, params(agent.actor)[k]) for k, v in actor.items())


class LatentNorm(Objective):
    """A test objective: pull the critic-trunk latent towards norm `scale`, with `scale` learned."""

    name = "latent_norm"

    def __init__(self):
        super().__init__()
        self.scale = torch.nn.Parameter(torch.tensor(1.0))

    def loss(self, agent, encoded, batch, step):
        z = encoded.trunk
        loss = (z.norm(dim=-1) - self.scale).pow(2).mean()
        return loss, {"latent_norm_loss": loss.detach()}


def test_an_objective_trains_encoder_trunk_and_its_own_parameters_not_the_actor():
    objective = LatentNorm()
    agent = make(objectives=[objective])
    plain = make()
    batch = random_batch()
    torch.manual_seed(5)
    metrics = agent.update(copy.deepcopy(batch), 10_000)
    torch.manual_seed(5)
    plain.update(copy.deepcopy(batch), 10_000)
    assert "latent_norm_loss" in metrics
    assert objective.scale.item() != 1.0
    assert not torch.equal(agent.encoder.convnet[0].weight, plain.encoder.convnet[0].weight)
    assert not torch.equal(agent.critic.trunk[0].weight, plain.critic.trunk[0].weight)
    # The Q heads see the objective only through the shared trunk's output, which the critic step reads before it
    # moves: their step is the plain agent's, bit for bit.
    for head in ("q1", "q2"):
        for (key, p), q in zip(getattr(agent.critic, head).named_parameters(), getattr(plain.critic, head).parameters()):
            assert torch.equal(p, q), f"{head}.{key}: the objective reached a Q head"
    # The objective's loss has no path to the actor (whose update reads a detached h) nor to the Q heads.
    fresh = make(objectives=[LatentNorm()])
    loss, _ = fresh.objectives[0].loss(fresh, fresh.encode(batch.obs), batch, 10_000)
    loss.backward()
    assert all(p.grad is None for p in fresh.actor.parameters())
    assert all(p.grad is None for p in [*fresh.critic.q1.parameters(), *fresh.critic.q2.parameters()])
    assert fresh.critic.trunk[0].weight.grad.abs().sum() > 0 and fresh.encoder.convnet[0].weight.grad.abs().sum() > 0


def test_same_seed_same_updates_bit_for_bit():
    first, second = make(seed=4), make(seed=4)
    for agent in (first, second):
        torch.manual_seed(9)
        for i in range(2):
            agent.update(random_batch(seed=i), 10_000)
    for p, q in zip(first.encoder.parameters(), second.encoder.parameters()):
        assert torch.equal(p, q)


def test_acting_uses_the_scheduled_std_and_the_mean_in_eval():
    agent = make(["stddev_schedule=linear(1.0,0.1,100)"])
    obs = random_batch(1).obs[0].numpy()
    mean = agent.act(obs, step=0, eval_mode=True)
    assert (mean == agent.act(obs, step=0, eval_mode=True)).all()
    early = torch.tensor(np.array([agent.act(obs, 0, False) for _ in range(200)]))
    late = torch.tensor(np.array([agent.act(obs, 100, False) for _ in range(200)]))
    assert early.abs().max() <= 1.0 and late.std() < early.std()
    assert late.mean(0).sub(torch.tensor(mean)).abs().max() < 0.05


def test_state_observations_use_the_mlp_encoder_unaugmented():
    agent = make(obs_shape=(5,), dtype=torch.float32)
    assert agent.encoder.repr_dim == 256 and not agent.augment
    assert not any(isinstance(m, torch.nn.Conv2d) for m in agent.encoder.modules())
    twin, batch = copy.deepcopy(agent), random_batch(obs_shape=(5,), dtype=torch.float32)
    torch.manual_seed(3)
    metrics = agent.update(copy.deepcopy(batch), 10_000)
    # By hand on the raw states (no shift draws on states: the target noise is the update's first draw).
    torch.manual_seed(3)
    h = twin.encoder(batch.obs)
    with torch.no_grad():
        next_h = twin.encoder(batch.next_obs)
    loss, _ = twin.critic_loss(twin.critic.trunk(h), batch.action, batch.reward, batch.discount, next_h, 10_000)
    assert metrics["critic_loss"].item() == pytest.approx(loss.item(), rel=1e-6)
    loss.backward()
    for (name, p), q in zip(agent.encoder.named_parameters(), twin.encoder.parameters()):
        assert torch.allclose(p.grad, q.grad, atol=1e-6), name


def test_bf16_autocasts_the_update_and_logs_fp32_losses_close_to_fp32s():
    """The same weights, batch and draws under precision=fp32 and bf16: bf16's losses are fp32 tensors within
    bf16's rounding (about 1% here) of fp32's, and not equal to them (the autocast is in force); the weights stay
    fp32 for both."""
    fp32, bf16 = make(["precision=fp32"]), make(["precision=bf16"])
    batch = random_batch()
    metrics = {}
    for name, agent in (("fp32", fp32), ("bf16", bf16)):
        torch.manual_seed(1)
        metrics[name] = agent.update(copy.deepcopy(batch), 10_000)
        assert next(agent.encoder.parameters()).dtype == torch.float32
    for key in ("critic_loss", "critic_target_q", "critic_q1"):
        exact, rounded = metrics["fp32"][key], metrics["bf16"][key]
        assert rounded.dtype == torch.float32 and torch.isfinite(rounded)
        assert rounded.item() == pytest.approx(exact.item(), rel=3e-2), key
    assert metrics["bf16"]["critic_loss"].item() != metrics["fp32"]["critic_loss"].item()
    assert torch.equal(metrics["bf16"]["batch_reward"], metrics["fp32"]["batch_reward"])  # the same batch


def proprio_agent(seed=0):
    torch.manual_seed(seed)
    cfg = load_config(SMALL + ["task=adroit/pen"])
    return DrQV2Agent((3, 84, 84), torch.uint8, 3, cfg, "cpu", proprio_dim=24)


def test_proprioception_is_fused_after_the_trunk_as_drm_does():
    agent = proprio_agent()
    h = torch.randn(5, agent.encoder.repr_dim)
    q = torch.randn(5, 24)
    action = torch.rand(5, 3) * 2 - 1
    for net in (agent.actor, agent.critic):
        state_encoder, fusion = net.fusion.state_encoder, net.fusion.fusion
        assert [m.out_features for m in state_encoder if isinstance(m, torch.nn.Linear)] == [32, 16]
        assert [m.out_features for m in fusion if isinstance(m, torch.nn.Linear)] == [32, 16]
    # f = Fusion(trunk(h) + StateEncoder(q)): by hand from the Linear weights.
    relu = torch.relu
    lin = lambda layer, x: x @ layer.weight.T + layer.bias  # noqa: E731
    se, fu = agent.critic.fusion.state_encoder, agent.critic.fusion.fusion
    f = lin(fu[2], relu(lin(fu[0], agent.critic.trunk(h) + lin(se[2], relu(lin(se[0], q))))))
    q1, _ = agent.critic(h, action, q)
    q1_by_hand = agent.critic.q1(torch.cat([f, action], -1))
    torch.testing.assert_close(q1, q1_by_hand)
    # The hand state changes what actor and critic output; the image trunk alone does not see it.
    other = q + 1.0
    assert not torch.allclose(agent.critic(h, action, q)[0], agent.critic(h, action, other)[0])
    assert not torch.allclose(agent.actor(h, 0.1, q).mean, agent.actor(h, 0.1, other).mean)
    with pytest.raises(ValueError, match="pass the proprio vector"):
        agent.actor(h, 0.1)


def test_a_proprio_update_trains_the_fusion_and_uses_the_next_hand_state_in_the_target():
    agent = proprio_agent()
    batch = random_batch(obs_shape=(3, 84, 84))
    g = torch.Generator().manual_seed(3)
    batch.proprio, batch.next_proprio = torch.randn(8, 24, generator=g), torch.randn(8, 24, generator=g)
    twin = copy.deepcopy(agent)
    before = {name: params(getattr(agent, name)) for name in ("actor", "critic")}
    agent.update(copy.deepcopy(batch), step=10_000)
    for name in ("actor", "critic"):
        after = params(getattr(agent, name))
        moved = [k for k in after if k.startswith("fusion.") and not torch.equal(before[name][k], after[k])]
        assert len(moved) == 8, f"{name}: {moved}"
    # The target reads the hand state m steps later and only that one; the online Q reads the one at t.
    h, next_h = (twin.encoder(o) for o in (batch.obs, batch.next_obs))
    z = twin.critic.trunk(h)

    def target_and_q(proprio, next_proprio):
        torch.manual_seed(7)  # the same target noise every time
        loss, metrics = twin.critic_loss(z, batch.action, batch.reward, batch.discount, next_h, 10_000,
                                         proprio, next_proprio)
        return metrics["critic_target_q"], loss

    target, loss = target_and_q(batch.proprio, batch.next_proprio)
    target_other_start, loss_other_start = target_and_q(batch.proprio + 1.0, batch.next_proprio)
    target_other_end, _ = target_and_q(batch.proprio, batch.next_proprio + 1.0)
    assert torch.equal(target, target_other_start) and not torch.equal(loss, loss_other_start)
    assert not torch.equal(target, target_other_end)


def test_without_proprio_the_networks_are_drqv2s():
    agent = make()
    assert agent.actor.fusion is None and agent.critic.fusion is None
    assert not any(name.startswith("fusion") for name in agent.critic.state_dict())
    with pytest.raises(ValueError, match="no proprioception fusion"):  # a hand state is never dropped silently
        agent.act(np.zeros((9, 84, 84), np.uint8), 0, eval_mode=True, proprio=np.zeros(24, np.float32))


def test_make_agent_fuses_what_the_config_asks_for():
    from srl.agents import make_agent

    for overrides, fused in ((["task=adroit/pen"], True), (["task=adroit/pen", "proprio=false"], False)):
        agent = make_agent(load_config(SMALL + overrides), (3, 84, 84), torch.uint8, 24, "cpu")
        assert (agent.actor.fusion is not None) == fused and (agent.critic.fusion is not None) == fused
        if fused:
            assert agent.actor.fusion.state_encoder[0].in_features == 24


@pytest.mark.parametrize("backbone", ["drqv2", "sac"])
def test_agent_none_is_the_backbone_alone_as_agent_drqv2_is(tmp_path, backbone):
    """The name that reads right on both backbones trains exactly what the first name does, in its own folder."""
    from srl.agents import make_agent
    from srl.training.rundir import run_directory

    task = ["task=gym/continuous_cartpole", f"backbone={backbone}", *SMALL]
    agents, folders = [], []
    for name in ("none", "drqv2"):
        torch.manual_seed(0)
        cfg = load_config([f"agent={name}", *task])
        agents.append(make_agent(cfg, (4,), torch.float32, 1, "cpu"))
        folders.append(run_directory(cfg).parent.name)
    g = torch.Generator().manual_seed(1)
    batch = Batch(obs=torch.randn(8, 4, generator=g), action=torch.rand(8, 1, generator=g) * 2 - 1,
                  reward=torch.rand(8, 1, generator=g), discount=torch.full((8, 1), 0.99),
                  next_obs=torch.randn(8, 4, generator=g))
    for agent in agents:
        torch.manual_seed(3)
        agent.update(copy.deepcopy(batch), 10_000)
    for module in ("encoder", "critic", "actor"):
        first, second = params(getattr(agents[0], module)), params(getattr(agents[1], module))
        assert first.keys() == second.keys() and all(torch.equal(first[k], second[k]) for k in first), module
    suffix = "" if backbone == "drqv2" else "_sac"
    assert folders == [f"none{suffix}", f"drqv2{suffix}"] and not agents[0].objectives
