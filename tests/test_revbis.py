"""RevBis: each term of its loss by hand, the coefficients' softmax and their loss, the fixed variant, where the
gradients go, the critic reading the learned action encoding, the order of its step, and real runs."""

import csv
import math

import numpy as np
import pytest
import torch

from srl.agents import make_agent
from srl.agents.objectives.revbis import ActionEncoding, metric_losses, their_distance
from srl.config import load_config
from srl.data.replay import Batch
from srl.errors import UserError
from test_objectives import encode

STATES, ACTIONS, B = (5,), 3, 6
SMALL = ["hidden_dim=32", "feature_dim=6", f"batch_size={B}"]


def make(overrides=(), backbone="drqv2", obs_shape=STATES, dtype=torch.float32):
    torch.manual_seed(0)
    cfg = load_config(["agent=revbis", f"backbone={backbone}", *SMALL, *overrides])
    return make_agent(cfg, obs_shape, dtype, ACTIONS, "cpu")


def batch(size=B, obs_shape=STATES, dtype=torch.float32, seed=1):
    g = torch.Generator().manual_seed(seed)

    def obs():
        if dtype == torch.uint8:
            return torch.randint(0, 256, (size, *obs_shape), dtype=dtype, generator=g)
        return torch.randn(size, *obs_shape, generator=g)

    reward = torch.tensor([0.0, 0.0, 2.5, 0.0, 0.3, 1.0])[:size, None]  # sparse n-step returns, one gap past Huber's 1
    return Batch(obs=obs(), action=torch.rand(size, ACTIONS, generator=g) * 2 - 1, reward=reward,
                 discount=torch.full((size, 1), 0.99 ** 3), next_obs=obs())


def numpy(t):
    return t.detach().double().numpy()


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def u_by_hand(x, y, beta=0.1):
    """Their diff: half the sum of the norms plus beta times the angle of the cosine clipped to [1e-4, 0.9999]."""
    cos = np.clip((unit(x) * unit(y)).sum(-1), 1e-4, 0.9999)
    return 0.5 * (np.linalg.norm(x, axis=-1) + np.linalg.norm(y, axis=-1)) + beta * np.arctan2(np.sqrt(1 - cos**2), cos)


def huber(x):
    return np.where(np.abs(x) < 1, 0.5 * x**2, np.abs(x) - 0.5)


# --- the terms, on numbers worked out by hand ---

def test_their_distance_on_numbers_by_hand():
    x = torch.tensor([[3.0, 4.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    y = torch.tensor([[4.0, 3.0], [2.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    u, theta = their_distance(x, y, beta=0.1)
    # (3,4).(4,3) = 24 of 25: cos 0.96, theta = acos 0.96; norms 5 and 5.
    # Parallel: cos 1 clipped to 0.9999, theta = acos 0.9999 = 0.0141 (not 0); norms 1 and 2.
    # Orthogonal and opposite: cos 0 and -1 both clipped to 1e-4, theta = acos 1e-4 = pi/2 - 1e-4 (never past pi/2).
    expected_theta = [math.acos(0.96), math.acos(0.9999), math.acos(1e-4), math.acos(1e-4)]
    assert theta.tolist() == pytest.approx(expected_theta, abs=1e-5)  # fp32: 1 - 0.9999^2 keeps 4 digits
    assert u.tolist() == pytest.approx([5 + 0.1 * expected_theta[0], 1.5 + 0.1 * expected_theta[1],
                                        1 + 0.1 * expected_theta[2], 1 + 0.1 * expected_theta[3]], abs=1e-5)
    # On unit vectors the norm term is 1: U = 1 + 0.1 theta lies in [1.0014, 1.157], above a sparse target's 0.6.
    assert their_distance(torch.tensor([[1.0, 0.0]]), torch.tensor([[0.0, 1.0]]), 0.1)[0].item() == pytest.approx(
        1 + 0.1 * (math.pi / 2 - 1e-4), abs=1e-6)


def test_the_broadcast_target_and_its_two_losses_by_hand():
    g = torch.tensor([0.0, 1.0])  # two pairs: reward gaps
    n = torch.tensor([1.1, 1.3])  # next-state distances
    d = torch.tensor([1.05, 1.2], requires_grad=True)  # encoder-side distances
    c = torch.tensor(0.5)
    target, encoder_loss, c_loss = metric_losses(g, n, d, c, c, broadcast=True)
    # T_ki = 0.5 g_k + 0.5 n_i: rows k = the reward gap's pair, columns i = the distance's pair.
    assert target.flatten().tolist() == pytest.approx([0.55, 0.65, 1.05, 1.15])
    # (T_ki - d_i): [[0.55 - 1.05, 0.65 - 1.2], [1.05 - 1.05, 1.15 - 1.2]] = [[-0.5, -0.55], [0, -0.05]]
    expected = (0.25 + 0.3025 + 0 + 0.0025) / 4
    assert encoder_loss.item() == pytest.approx(expected) and c_loss.item() == pytest.approx(expected)
    encoder_loss.backward()
    # d/dd_i mean_ki (T_ki - d_i)^2 = -2/4 sum_k (T_ki - d_i): pair 0 from -0.5 and 0, pair 1 from -0.55 and -0.05.
    assert d.grad.tolist() == pytest.approx([0.25, 0.3])
    paired, encoder_paired, _ = metric_losses(g, n, d.detach(), c, c, broadcast=False)
    assert paired.tolist() == pytest.approx([0.55, 1.15])  # T_i = 0.5 g_i + 0.5 n_i, each pair its own
    assert encoder_paired.item() == pytest.approx((0.5**2 + 0.05**2) / 2)


def test_the_coefficients_softmax_and_their_gradient_by_hand():
    raw = torch.tensor([math.log(3.0), 0.0], requires_grad=True)
    c = torch.softmax(raw, 0)
    assert c.tolist() == pytest.approx([0.75, 0.25])
    g, n, d = torch.tensor([0.0, 1.0]), torch.tensor([1.1, 1.3]), torch.tensor([1.05, 1.2], requires_grad=True)
    _, encoder_loss, c_loss = metric_losses(g, n, d, c[0], c[1])
    encoder_loss.backward(retain_graph=True)
    assert raw.grad is None  # the encoder side reads sg T: nothing reaches the coefficients
    d.grad = None
    c_loss.backward()
    assert d.grad is None  # c_loss reads sg d: nothing reaches the encoder
    # T_ki = 0.75 g_k + 0.25 n_i; r_ki = T_ki - d_i = [[0.275 - 1.05, 0.325 - 1.2], [1.025 - 1.05, 1.075 - 1.2]].
    r = np.array([[0.275 - 1.05, 0.325 - 1.2], [1.025 - 1.05, 1.075 - 1.2]])
    dc0 = (2 * r * np.array([[0.0], [1.0]])).mean()  # dL/dc_0 = mean 2 r_ki g_k
    dc1 = (2 * r * np.array([[1.1, 1.3]])).mean()  # dL/dc_1 = mean 2 r_ki n_i
    # Softmax Jacobian: dc_0/drho_0 = c_0 c_1 = -dc_0/drho_1, dc_1/drho_1 = c_0 c_1 = -dc_1/drho_0.
    j = 0.75 * 0.25
    assert raw.grad.tolist() == pytest.approx([j * (dc0 - dc1), j * (dc1 - dc0)])


@pytest.mark.parametrize("switch", [None, "revbis.reward_pairing=paired", "revbis.normalize=false",
                                    "revbis.state_projection=linear_ln_tanh", "revbis.reward_gap=abs"])
def test_the_objectives_loss_term_by_term_against_numpy(switch):
    agent = make([switch] if switch else [])
    objective, data = agent.objectives[0], batch()
    paired, normalize = switch == "revbis.reward_pairing=paired", switch != "revbis.normalize=false"
    norm = unit if normalize else (lambda x: x)  # noqa: E731
    with torch.no_grad():
        objective.raw_c.copy_(torch.tensor([0.3, -0.2]))  # coefficients away from (1/2, 1/2)
    torch.manual_seed(4)
    loss, metrics = objective.loss(agent, encode(agent, data), data, 10_000)
    torch.manual_seed(4)
    perm = torch.randperm(B).numpy()
    with torch.no_grad():
        h, h_next = numpy(agent.encoder(data.obs)), numpy(agent.encoder(data.next_obs))
        a_enc = numpy(agent.critic.action_encoder(data.action))
    w, b = numpy(objective.proj_s[0].weight), numpy(objective.proj_s[0].bias)

    def project(x):  # only the Linear of proj_s (theirs), or the whole Linear -> LayerNorm -> tanh; then N
        y = x @ w.T + b
        if switch == "revbis.state_projection=linear_ln_tanh":
            y = (y - y.mean(-1, keepdims=True)) / np.sqrt(y.var(-1, keepdims=True) + 1e-5)
            y = np.tanh(y * numpy(objective.proj_s[1].weight) + numpy(objective.proj_s[1].bias))
        return norm(y)

    z, z_next = project(h), project(h_next)

    def p(x):
        w1, b1 = numpy(objective.proj_sa[0].weight), numpy(objective.proj_sa[0].bias)
        w2, b2 = numpy(objective.proj_sa[2].weight), numpy(objective.proj_sa[2].bias)
        return norm(np.maximum(x @ w1.T + b1, 0) @ w2.T + b2)

    u = p(np.concatenate([z, a_enc], -1))
    d = u_by_hand(u, u[perm])  # u_i against u_perm(i): the same projection of the permuted rows
    n = u_by_hand(z_next, z_next[perm])
    r = numpy(data.reward[:, 0])
    g = np.abs(r - r[perm]) if switch == "revbis.reward_gap=abs" else huber(r - r[perm])
    c = np.exp([0.3, -0.2]) / np.exp([0.3, -0.2]).sum()
    if paired:  # each pair's own gap: T_i = c_0 g_i + c_1 n_i
        target = c[0] * g + c[1] * n
        by_hand = ((target - d) ** 2).mean()
    else:  # every pair's gap against every pair's distance: T_ki = c_0 g_k + c_1 n_i
        target = c[0] * g[:, None] + c[1] * n[None, :]
        by_hand = ((target - d[None, :]) ** 2).mean()
    assert metrics["revbis_distance"].item() == pytest.approx(d.mean(), rel=1e-5)
    assert metrics["revbis_next_distance"].item() == pytest.approx(n.mean(), rel=1e-5)
    assert metrics["revbis_reward_gap"].item() == pytest.approx(g.mean(), rel=1e-5)
    assert metrics["revbis_target"].item() == pytest.approx(target.mean(), rel=1e-5)
    assert (metrics["revbis_c_reward"].item(), metrics["revbis_c_next"].item()) == pytest.approx(tuple(c), rel=1e-6)
    assert metrics["revbis_loss"].item() == pytest.approx(by_hand, rel=1e-5)
    assert loss.item() == pytest.approx(2 * by_hand, rel=1e-5)  # the encoder side plus c_loss, the same value
    assert (np.abs(r - r[perm]) > 1).any()  # Huber's linear branch is in it (the 2.5 return's gaps)


def test_the_gradients_go_where_their_optimisers_take_them():
    agent = make()
    objective, data = agent.objectives[0], batch()
    loss, _ = objective.loss(agent, encode(agent, data), data, 10_000)
    loss.backward()
    moved = lambda m: any(q.grad is not None and q.grad.abs().sum() > 0 for q in m.parameters())  # noqa: E731
    assert moved(agent.encoder) and moved(objective.proj_s[0]) and moved(objective.proj_sa)
    assert moved(agent.critic.action_encoder) and objective.raw_c.grad.abs().sum() > 0
    assert not moved(objective.proj_s[1]) and not moved(agent.critic.trunk)  # proj_s's LayerNorm unused; no trunk
    groups = agent.objective_opt.param_groups
    in_objective_opt = {id(q) for group in groups for q in group["params"]}
    assert all(id(q) in in_objective_opt for q in agent.critic.action_encoder.parameters())  # their SimSR_sa_opt
    assert all(id(q) in {id(x) for x in agent.critic_opt.param_groups[0]["params"]}
               for q in agent.critic.action_encoder.parameters())  # and their encoder_opt, for the critic's loss
    coef = make(["revbis.coef_lr=3e-4"])
    assert [group["lr"] for group in coef.objective_opt.param_groups] == [1e-4, 3e-4]  # their c_optimizer apart


def test_the_critic_and_its_target_read_the_online_action_encoding():
    agent = make()
    encoder = agent.critic.action_encoder
    assert isinstance(encoder, ActionEncoding) and encoder.dim == int(1.25 * ACTIONS) + 1 == 4
    assert agent.critic_target.action_encoder is encoder  # their critic_target is called with the online act_tok
    assert agent.critic.q1[0].in_features == 6 + 4
    assert all(q.requires_grad for q in encoder.parameters())
    assert not any(q.requires_grad for name, q in agent.critic_target.named_parameters()
                   if not name.startswith("action_encoder"))
    h, a = torch.randn(4, agent.encoder.repr_dim), torch.rand(4, ACTIONS)
    q1, _ = agent.critic(h, a)
    assert torch.allclose(q1, agent.critic.q1(torch.cat([agent.critic.trunk(h), encoder(a)], -1)))
    before = [q.detach().clone() for q in encoder.parameters()]
    agent.soft_update_target()  # the target's EMA leaves the shared encoder as it is
    assert all(torch.equal(x, q) for x, q in zip(before, encoder.parameters()))
    plain = make(["revbis.critic_reads_encoding=false"])
    assert plain.critic.action_encoder is None and plain.critic.q1[0].in_features == 6 + ACTIONS
    assert plain.objectives[0].action_encoder is plain.objectives[0].own_action  # the metric's alone
    assert make(["revbis.action_latent_dim=7"]).critic.action_encoder.dim == 7


def test_the_fixed_variant_is_their_mico_folder():
    agent = make(["revbis.coefficients=fixed", "revbis.pairs_of=state"])
    objective, data = agent.objectives[0], batch()
    assert objective.raw_c is None and all(group["params"] for group in agent.objective_opt.param_groups)
    torch.manual_seed(4)
    loss, metrics = objective.loss(agent, encode(agent, data), data, 10_000)
    torch.manual_seed(4)
    perm = torch.randperm(B).numpy()
    with torch.no_grad():
        z = numpy(objective.project_state(agent.encoder(data.obs)))
        z_next = numpy(objective.project_state(agent.encoder(data.next_obs)))
    r, gamma = numpy(data.reward[:, 0]), 0.99 ** 3
    target = huber(r - r[perm])[:, None] + gamma * u_by_hand(z_next, z_next[perm])[None, :]  # r_diff + discount n
    by_hand = ((target - u_by_hand(z, z[perm])[None, :]) ** 2).mean()  # the states' own distance
    assert loss.item() == pytest.approx(by_hand, rel=1e-5) and "revbis_c_loss" not in metrics
    assert (metrics["revbis_c_reward"].item(), metrics["revbis_c_next"].item()) == pytest.approx((1.0, gamma))
    loss.backward()
    assert not any(q.grad is not None for q in agent.critic.action_encoder.parameters())  # the states alone
    with pytest.raises(UserError, match="revbis.coef_lr=0.001 is the rate of the adaptive coefficients"):
        load_config(["agent=revbis", "revbis.coefficients=fixed", "revbis.coef_lr=1e-3"])


def test_paired_rewards_and_the_other_switches():
    data = batch()
    for overrides in (["revbis.reward_pairing=paired"], ["revbis.reward_gap=abs"], ["revbis.normalize=false"],
                      ["revbis.state_projection=linear_ln_tanh"], ["revbis.second=target"]):
        agent = make(overrides)
        objective = agent.objectives[0]
        torch.manual_seed(4)
        loss, metrics = objective.loss(agent, encode(agent, data), data, 10_000)
        assert math.isfinite(loss.item()), overrides
        if overrides == ["revbis.reward_gap=abs"]:
            torch.manual_seed(4)
            perm = torch.randperm(B)
            assert metrics["revbis_reward_gap"].item() == pytest.approx(
                (data.reward[:, 0] - data.reward[perm, 0]).abs().mean().item())
        if overrides == ["revbis.normalize=false"]:
            assert metrics["revbis_distance"].item() != pytest.approx(1 + 0.1 * metrics["revbis_angle"].item())
    target = make(["revbis.second=target"])
    objective = target.objectives[0]
    assert objective.target_encoder is not None and not any(q.requires_grad for q in objective.target_proj.parameters())
    with torch.no_grad():
        for q in objective.target_encoder.parameters():
            q.zero_()
    objective.loss(target, encode(target, data), data, 10_000)
    for moved, q in zip(objective.target_encoder.parameters(), target.encoder.parameters()):
        assert torch.allclose(moved, 0.01 * q)  # the EMA from 0 by revbis.target_tau
    assert make(["revbis.second=target"], backbone="sac").objectives[0].target_encoder is None  # SAC's own copy


def test_defaults_follow_their_released_code():
    cfg = load_config(["agent=revbis", "task=dmc/cartpole_swingup"])
    revbis = cfg.revbis
    assert (revbis.coefficients, revbis.pairs_of, revbis.reward_pairing, revbis.reward_gap, revbis.beta) == (
        "adaptive", "state_action", "broadcast", "huber", 0.1)
    assert (revbis.normalize, revbis.state_projection, revbis.second, revbis.encoder_step) == (
        True, "linear", "stopgrad", "last")
    assert (cfg.batch_size, cfg.update_every_steps, cfg.nstep, cfg.lr) == (1024, 2, 3, 1e-4)  # their config.yaml
    assert load_config(["agent=revbis", "task=dmc/cartpole_swingup", "batch_size=256"]).batch_size == 256
    assert load_config(["agent=revbis", "task=dmc/walker_walk"]).batch_size == 512  # the task preset comes after
    assert load_config(["agent=srl", "task=dmc/cartpole_swingup"]).batch_size == 256  # no other method's batch moves


def test_its_step_comes_after_the_actors_and_the_target_on_fresh_shifts(monkeypatch):
    import srl.agents.backbones.drqv2 as drqv2

    agent = make(obs_shape=(9, 84, 84), dtype=torch.uint8)
    objective = agent.objectives[0]
    events = []
    shifts = []
    real_shift = drqv2.random_shift

    def shift(images, **kwargs):
        out = real_shift(images, **kwargs)
        shifts.append(out)
        return out

    monkeypatch.setattr(drqv2, "random_shift", shift)
    agent.actor_opt.register_step_post_hook(lambda *a: events.append("actor"))
    agent.critic_opt.register_step_post_hook(lambda *a: events.append("critic"))
    agent.representation_opt.register_step_post_hook(lambda *a: events.append("metric"))
    real_target = agent.soft_update_target
    monkeypatch.setattr(agent, "soft_update_target", lambda: (events.append("target"), real_target()))
    real_loss = objective.loss

    def loss(agent_, encoded, data, step):
        events.append(("metric loss", torch.equal(data.obs, shifts[-2])))  # the shifts drawn just before it
        return real_loss(agent_, encoded, data, step)

    monkeypatch.setattr(objective, "loss", loss)
    agent.update(batch(obs_shape=(9, 84, 84), dtype=torch.uint8), 10_000)
    assert events == ["critic", "actor", "target", ("metric loss", True), "metric"]
    assert len(shifts) == 4  # the critic's obs and next obs, then the metric's own two


def test_on_sac_its_step_comes_after_the_actors_the_temperatures_and_the_targets(monkeypatch):
    agent = make(backbone="sac")
    assert agent.objectives[0].encoder_step == "last" and agent.num_updates == 0  # an update that steps them all
    events = []
    for name in ("critic_opt", "actor_opt", "alpha_opt", "representation_opt"):
        getattr(agent, name).register_step_post_hook(lambda *a, name=name: events.append(name[:-4]))
    real_targets, real_loss = agent.soft_update_targets, agent.objectives[0].loss
    monkeypatch.setattr(agent, "soft_update_targets", lambda: (events.append("targets"), real_targets()))
    monkeypatch.setattr(agent.objectives[0], "loss", lambda *a: (events.append("metric loss"), real_loss(*a))[1])
    agent.update(batch(), 10_000)
    assert events == ["critic", "actor", "alpha", "targets", "metric loss", "representation"]


def test_the_probes_read_its_state_latent():
    agent = make(backbone="sac")
    data = batch()
    z = agent.objectives[0].latent.encode(agent, data.obs, augment=False)  # as srl probe reads an objective's
    assert z.shape == (B, 6) and torch.allclose(z.norm(dim=-1), torch.ones(B))
    assert torch.allclose(z, agent.objectives[0].project_state(agent.encoder(data.obs)))


def test_the_sac_backbone_reads_the_policys_scale_for_the_encoding():
    agent = make(["sac.action_scale=2.0"], backbone="sac")
    objective, data = agent.objectives[0], batch()
    seen = []
    encoder = agent.critic.action_encoder
    hook = encoder.register_forward_pre_hook(lambda module, args: seen.append(args[0].abs().max().item()))
    agent.objective_loss(encode(agent, data), data, 10_000, {})
    hook.remove()
    assert max(seen) <= 1.0  # the batch's actions in [-1, 1], not the environment's [-2, 2] of d45
    assert objective.encoder_step == "last"


# --- real runs ---

def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_revbis_trains_on_dmc_pixels_with_its_coefficients_logged(tiny):
    from srl.training.trainer import Trainer

    run_dir = Trainer(load_config(tiny + ["agent=revbis", "num_train_frames=400"]), quiet=True).run()
    updated = [r for r in rows(run_dir / "train.csv") if r["critic_loss"]]
    assert str(run_dir).endswith("cartpole_balance/revbis/seed1") and len(updated) == 3
    for column in ("revbis_loss", "revbis_c_loss", "revbis_c_reward", "revbis_c_next", "revbis_distance",
                   "revbis_next_distance", "revbis_target"):
        assert all(math.isfinite(float(r[column])) for r in updated), column
    assert all(float(r["revbis_c_reward"]) + float(r["revbis_c_next"]) == pytest.approx(1.0, abs=1e-5)
               for r in updated)


@pytest.mark.slow
@pytest.mark.parametrize("task, obs", [("gym/sparse_pendulum", "states"), ("dmc/cartpole_balance", "states")])
def test_revbis_trains_on_sac_and_on_states(tiny, task, obs):
    from srl.training.trainer import Trainer

    backbone = ["backbone=sac"] if task.startswith("gym") else []
    keys = [o for o in tiny if not o.startswith("task=")]
    cfg = load_config([f"task={task}", *keys, "agent=revbis", f"obs={obs}", "frame_stack=1",
                       "num_train_frames=400", *backbone])
    run_dir = Trainer(cfg, quiet=True).run()
    updated = [r for r in rows(run_dir / "train.csv") if r.get("revbis_loss")]
    assert updated and all(math.isfinite(float(r["revbis_c_next"])) for r in updated)
