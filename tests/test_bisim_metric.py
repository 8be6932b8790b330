import math

import numpy as np
import pytest
import torch

from srl.bisim.metric import latent_distance, pair_permutation, w2_diagonal_gaussian, weak_bisim_target

GAMMA, MU_C = 0.99, 0.5


def shift_model(z, a):
    """A deterministic latent model one can follow by hand: z' = z + a."""
    return z + a, torch.zeros_like(z)


def test_w2_closed_form_against_monte_carlo():
    rng = np.random.default_rng(0)
    mu_i, mu_j = rng.normal(size=3), rng.normal(size=3)
    sigma_i, sigma_j = rng.uniform(0.2, 2.0, 3), rng.uniform(0.2, 2.0, 3)
    n = 200_000
    # Independent coordinates: the optimal coupling is the quantile coupling in each coordinate.
    x = np.sort(mu_i + sigma_i * rng.normal(size=(n, 3)), axis=0)
    y = np.sort(mu_j + sigma_j * rng.normal(size=(n, 3)), axis=0)
    monte_carlo = math.sqrt(((x - y) ** 2).sum(1).mean())
    closed = w2_diagonal_gaussian(*(torch.tensor(v) for v in (mu_i, sigma_i, mu_j, sigma_j))).item()
    assert closed == pytest.approx(monte_carlo, rel=0.01)
    assert w2_diagonal_gaussian(torch.ones(3), torch.zeros(3), torch.zeros(3), torch.zeros(3)).item() == \
        pytest.approx(math.sqrt(3))


def test_distances():
    a, b = torch.tensor([[0.0, 3.0]]), torch.tensor([[4.0, 0.0]])
    assert latent_distance(a, b, "l2").item() == pytest.approx(5.0)
    assert latent_distance(a, b, "l1").item() == pytest.approx(7.0)
    assert latent_distance(a, b, "huber_elementwise").tolist() == [[3.5, 2.5]]
    z = torch.zeros(1, 2, requires_grad=True)
    latent_distance(z, z.detach(), "l2").sum().backward()
    assert torch.isfinite(z.grad).all()  # no 0/0 at a zero distance: the subgradient 0
    assert torch.equal(z.grad, torch.zeros(1, 2))
    apart = torch.tensor([[0.0, 3.0]], requires_grad=True)
    latent_distance(apart, b, "l2").sum().backward()
    torch.testing.assert_close(apart.grad, torch.tensor([[-0.8, 0.6]]))  # (a - b) / |a - b|


def test_permutation_pairs_every_sample_once():
    perm = pair_permutation(64, generator=torch.Generator().manual_seed(0))
    assert sorted(perm.tolist()) == list(range(64))


def test_one_step_target_is_dbc_with_the_margin_for_the_reward_difference():
    g = torch.Generator().manual_seed(1)
    z, actions = torch.randn(16, 4, generator=g), torch.randn(16, 1, 4, generator=g)
    perm = pair_permutation(16, generator=g)
    weights = torch.nn.Linear(8, 4)
    model = lambda z, a: (weights(torch.cat([z, a], -1)), torch.zeros_like(z))  # noqa: E731
    noise = lambda z_i, z_j: (z_i - z_j).abs().sum(-1) * 0.1  # noqa: E731
    target = weak_bisim_target(z, actions, perm, model, noise, GAMMA, MU_C,
                               generator=torch.Generator().manual_seed(7)).value
    xi = torch.randn(16, generator=torch.Generator().manual_seed(7))
    eps = MU_C + xi * noise(z, z[perm])
    mu = model(z, actions[:, 0])[0].detach()
    dbc = eps + GAMMA * w2_diagonal_gaussian(mu, torch.zeros_like(mu), mu[perm], torch.zeros_like(mu))
    assert torch.allclose(target, dbc, atol=1e-5)


def test_two_step_target_by_hand_for_three_pairs():
    z = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    actions = torch.tensor([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 0.0], [0.0, 0.0]], [[0.0, -1.0], [1.0, 1.0]]])
    perm = torch.tensor([1, 2, 0])
    noise = lambda z_i, z_j: torch.full((z_i.shape[0],), 0.2)  # noqa: E731
    target, margin, level = weak_bisim_target(z, actions, perm, shift_model, noise, 0.9, 0.5,
                                              generator=torch.Generator().manual_seed(3))
    g = torch.Generator().manual_seed(3)
    xi0, xi1 = torch.randn(3, generator=g), torch.randn(3, generator=g)
    # z^2 = z + a_0 + a_1: [1,1], [1,0], [1,2]; pairs (0,1), (1,2), (2,0).
    z2 = np.array([[1.0, 1.0], [1.0, 0.0], [1.0, 2.0]])
    end = [np.linalg.norm(z2[i] - z2[j]) for i, j in ((0, 1), (1, 2), (2, 0))]  # 1, 2, 1
    expected = [(0.5 + 0.2 * xi0[i].item()) + 0.9 * (0.5 + 0.2 * xi1[i].item()) + 0.81 * end[i] for i in range(3)]
    assert target.tolist() == pytest.approx(expected, abs=1e-5)
    assert level.tolist() == pytest.approx([0.2] * 3)
    assert margin.tolist() == pytest.approx((0.5 + 0.2 * xi0).tolist())


@pytest.mark.parametrize("mode", ["consecutive", "mean_margin", "margin_only"])
def test_alternative_targets_by_hand(mode):
    z = torch.tensor([[0.0, 0.0], [3.0, 4.0]])
    actions = torch.tensor([[[1.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]]])
    perm = torch.tensor([1, 0])
    noise = lambda z_i, z_j: torch.zeros(z_i.shape[0])  # noqa: E731
    target = weak_bisim_target(z, actions, perm, shift_model, noise, 0.9, 0.5, mode=mode).value
    d1, d2 = math.hypot(2.0, 4.0), math.hypot(1.0, 4.0)  # pair distances after one and two steps
    expected = {"consecutive": 0.5 + 0.9 * d1 + 0.81 * d2, "mean_margin": 0.5 + 0.9 * 0.5 + 0.81 * d2,
                "margin_only": 0.5 + 0.9 * 0.5}[mode]  # the control: the margins alone, whatever the distances
    assert target.tolist() == pytest.approx([expected, expected], abs=1e-5)


def test_the_margin_noise_trains_theta_and_nothing_flows_to_the_latents_or_the_model():
    z = torch.randn(8, 4, requires_grad=True)
    scale = torch.nn.Parameter(torch.tensor(0.3))
    noise = lambda z_i, z_j: scale * (z_i - z_j).abs().sum(-1)  # noqa: E731  (reads the latents)
    weights = torch.nn.Linear(8, 4)
    model = lambda z, a: (weights(torch.cat([z, a], -1)), torch.zeros_like(z))  # noqa: E731
    target = weak_bisim_target(z, torch.randn(8, 2, 4), pair_permutation(8), model, noise, GAMMA, MU_C).value
    target.sum().backward()
    assert scale.grad is not None and scale.grad.abs() > 0
    assert z.grad is None and weights.weight.grad is None and weights.bias.grad is None


def test_pairs_stop_unrolling_where_either_episode_ends():
    z = torch.tensor([[0.0, 0.0], [3.0, 4.0], [0.0, 1.0]])
    actions = torch.tensor([[[1.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 5.0]]])
    perm = torch.tensor([1, 0, 2])  # pairs (0, 1), (1, 0) and the fixed point (2, 2)
    noise = lambda z_i, z_j: torch.zeros(z_i.shape[0])  # noqa: E731
    valid = torch.tensor([2, 1, 2])  # sample 1's episode ends after one step
    target = weak_bisim_target(z, actions, perm, shift_model, noise, 0.9, 0.5, valid_steps=valid).value
    one_step = 0.5 + 0.9 * math.hypot(2.0, 4.0)  # T^(1) for the pair that touches sample 1
    assert target.tolist() == pytest.approx([one_step, one_step, 0.5 + 0.9 * 0.5], abs=1e-5)


def test_a_probabilistic_model_enters_through_the_closed_form_w2():
    z = torch.tensor([[0.0, 0.0], [1.0, 0.0]])
    sigmas = torch.tensor([[0.5, 0.5], [2.0, 0.5]])
    model = lambda z, a: (z + a, sigmas)  # noqa: E731
    noise = lambda z_i, z_j: torch.zeros(z_i.shape[0])  # noqa: E731
    target = weak_bisim_target(z, torch.zeros(2, 1, 2), torch.tensor([1, 0]), model, noise, 0.9, 0.5).value
    assert target.tolist() == pytest.approx([0.5 + 0.9 * math.sqrt(1.0 + 1.5**2)] * 2, abs=1e-6)


def test_the_element_wise_target_shares_the_margins_across_dimensions():
    z = torch.tensor([[0.0, 0.0], [3.0, 4.0]])
    actions = torch.tensor([[[1.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]]])
    noise = lambda z_i, z_j: torch.zeros(z_i.shape[0])  # noqa: E731
    perm = torch.tensor([1, 0])
    for mode, expected in (("unrolled", [0.5 + 0.9 * 0.5 + 0.81 * 1.0, 0.5 + 0.9 * 0.5 + 0.81 * 4.0]),
                           ("consecutive", [0.5 + 0.9 * 2.0 + 0.81 * 1.0, 0.5 + 0.9 * 4.0 + 0.81 * 4.0])):
        target = weak_bisim_target(z, actions, perm, shift_model, noise, 0.9, 0.5, mode=mode, elementwise=True)
        assert target.value.shape == (2, 2)
        assert target.value[0].tolist() == pytest.approx(expected, abs=1e-6), mode
    valid = torch.tensor([1, 2])
    short = weak_bisim_target(z, actions, perm, shift_model, noise, 0.9, 0.5, valid_steps=valid, elementwise=True)
    assert short.value[1].tolist() == pytest.approx([0.5 + 0.9 * 2.0, 0.5 + 0.9 * 4.0], abs=1e-6)
