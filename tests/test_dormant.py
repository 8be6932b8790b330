"""DrM's dormant-ratio pieces against planted dead units and hand computations."""

import math

import pytest
import torch
import torch.nn as nn

from srl.agents.mechanisms.dormant import (
    DormantMonitor, dormant_ratio, dormant_std, expectile_loss, perturb_factor, perturb_linear_, target_lambda,
)
from srl.nets.actor_critic import Actor


def test_planted_dead_units_give_the_pooled_ratio():
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(6, 20), nn.ReLU(), nn.Linear(20, 10), nn.ReLU(), nn.Linear(10, 4))
    with torch.no_grad():
        net[0].weight[:5] = 0.0  # 5 of layer 1's 20 units output exactly 0 (zero bias too)
        net[0].bias[:5] = 0.0
        net[2].weight[:2] *= 1e-3  # 2 of layer 2's 10 units output about 1e-3 of the others
        net[2].bias[:2] = 0.0
    monitor = DormantMonitor(net)
    x = torch.randn(256, 6)
    with monitor.recording():
        net(x)
    # Pooled over 20 + 10 + 4 units; by hand from each layer's outputs, as DrM does it.
    outputs, h = [], x
    for layer in net:
        h = layer(h)
        if isinstance(layer, nn.Linear):
            outputs.append(h.detach().abs().mean(0))
    by_hand = sum(int((m < 0.025 * m.mean()).sum()) for m in outputs) / 34
    assert monitor.ratio() == pytest.approx(by_hand) and by_hand == pytest.approx(7 / 34)
    # Outside `recording` the hooks keep nothing: a later forward does not change the reading.
    net(torch.zeros(3, 6))
    assert monitor.ratio() == pytest.approx(7 / 34)
    monitor.remove()


def test_the_monitor_reads_the_actors_linear_layers_from_a_forward_the_update_makes():
    torch.manual_seed(1)
    actor = Actor(32, 3, 8, 16)
    with torch.no_grad():  # planted: 4 of the first policy layer's 16 units dead
        actor.policy[0].weight[:4] = 0.0
        actor.policy[0].bias[:4] = 0.0
    monitor = DormantMonitor(actor)
    assert len(monitor.layers) == 4  # trunk Linear and the three policy Linears
    h = torch.randn(64, 32)
    with monitor.recording():
        dist = actor(h, 0.2)
        dist.mean.sum().backward()  # gradients flow as usual
    assert actor.policy[4].weight.grad is not None
    # By hand from the four Linear outputs (pre-activation, pre-LayerNorm), pooled over 8 + 16 + 16 + 3 units.
    with torch.no_grad():
        lin = lambda layer, x: x @ layer.weight.T + layer.bias  # noqa: E731
        y1 = lin(actor.trunk[0], h)
        y2 = lin(actor.policy[0], torch.tanh(actor.trunk[1](y1)))
        y3 = lin(actor.policy[2], torch.relu(y2))
        y4 = lin(actor.policy[4], torch.relu(y3))
        torch.testing.assert_close(actor(h, 0.2).mean, torch.tanh(y4))  # the forward written out is the actor's
        means = [y.abs().mean(0) for y in (y1, y2, y3, y4)]
    by_hand = sum(int((m < 0.025 * m.mean()).sum()) for m in means) / 43
    assert monitor.ratio() == pytest.approx(by_hand) and 4 / 43 <= by_hand < 0.5
    with pytest.raises(RuntimeError, match="one recorded forward pass"):
        with monitor.recording():
            pass
        monitor.ratio()
    assert dormant_ratio([torch.tensor([1.0, 1.0, 0.0, 1.0])]) == 0.25


@pytest.mark.parametrize("beta,max_factor,expected", [(0.0, 1.0, 1.0), (0.1, 0.9, 0.8), (0.3, 1.0, 0.4),
                                                      (0.5, 1.0, 0.2), (0.9, 0.95, 0.2), (0.01, 0.95, 0.95)])
def test_perturb_factor_is_clipped(beta, max_factor, expected):
    assert perturb_factor(beta, max_factor=max_factor) == pytest.approx(expected)


def test_perturbation_blends_linear_layers_towards_a_fresh_init_and_leaves_the_rest():
    torch.manual_seed(2)
    net = nn.Sequential(nn.Conv2d(3, 4, 3), nn.Flatten(), nn.Linear(4 * 6 * 6, 8), nn.LayerNorm(8),
                        nn.Linear(8, 2))
    before = {k: v.clone() for k, v in net.state_dict().items()}
    torch.manual_seed(3)
    changed = perturb_linear_(net, 0.7)
    assert changed == ["2.weight", "2.bias", "4.weight", "4.bias"]
    # The same fresh draws by hand: orthogonal weights in layer order, zero biases.
    torch.manual_seed(3)
    fresh = [torch.nn.init.orthogonal_(torch.empty(8, 144)), torch.nn.init.orthogonal_(torch.empty(2, 8))]
    for (key, layer_fresh) in zip(("2", "4"), fresh):
        torch.testing.assert_close(net.state_dict()[f"{key}.weight"], 0.7 * before[f"{key}.weight"] + 0.3 * layer_fresh)
        torch.testing.assert_close(net.state_dict()[f"{key}.bias"], 0.7 * before[f"{key}.bias"])
    for key in ("0.weight", "0.bias", "3.weight", "3.bias"):
        assert torch.equal(net.state_dict()[key], before[key]), key


def test_dormant_std_and_target_lambda():
    assert dormant_std(0.2) == pytest.approx(0.5)
    assert dormant_std(1.0) == pytest.approx(1 / (1 + math.exp(-8)))
    assert dormant_std(0.0) == pytest.approx(1 / (1 + math.exp(2)))  # about 0.12
    assert target_lambda(0.2, 0.6) == pytest.approx(0.3)
    assert target_lambda(1.0, 0.6) < 1e-15 and target_lambda(0.0, 0.6) == pytest.approx(0.6, abs=3e-5)


def test_expectile_loss_by_hand():
    value = torch.tensor([1.0, 3.0, 2.0])
    q = torch.tensor([2.0, 1.0, 2.0])
    # u = -1 (weight 0.9), 2 (weight 0.1), 0 (weight 0.1): (0.9 + 0.4 + 0) / 3
    assert expectile_loss(value, q, 0.9).item() == pytest.approx((0.9 * 1 + 0.1 * 4) / 3)
    # The minimiser of a constant V over samples of Q is their upper expectile: above the mean for tau > 0.5.
    samples = torch.tensor([0.0, 0.0, 0.0, 4.0])
    v = torch.zeros((), requires_grad=True)
    opt = torch.optim.SGD([v], lr=0.5)
    for _ in range(500):
        opt.zero_grad()
        expectile_loss(v.expand(4), samples, 0.9).backward()
        opt.step()
    # tau-expectile e of {0,0,0,4}: 0.9 (4 - e) = 0.1 * 3 e  =>  e = 3.6 / 1.2 = 3
    assert v.item() == pytest.approx(3.0, abs=1e-4)
