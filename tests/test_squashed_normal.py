"""SAC's tanh-squashed Gaussian: its log-probability against a Monte Carlo estimate of the density."""

import math

import numpy as np
import pytest
import torch

from srl.nets.squashed_normal import LOG_STD_BOUNDS, SquashedNormal, bounded_log_std


@pytest.mark.parametrize("mean,std,scale", [(0.3, 0.8, 1.0), (-1.2, 0.5, 2.0), (2.0, 1.5, 1.0)])
def test_log_prob_matches_a_histogram_of_samples(mean, std, scale):
    torch.manual_seed(0)
    n = 2_000_000
    dist = SquashedNormal(torch.full((n, 1), mean), torch.full((n, 1), math.log(std)), scale)
    actions, log_probs = dist.rsample()
    width = 0.04 * scale
    edges = np.arange(-0.9 * scale, 0.9 * scale + 1e-9, width)
    counts, _ = np.histogram(actions.numpy().ravel(), bins=edges)
    empirical = counts / (n * width)
    centres = torch.tensor((edges[:-1] + edges[1:]) / 2, dtype=torch.float32)[:, None]
    one = SquashedNormal(torch.full_like(centres, mean), torch.full_like(centres, math.log(std)), scale)
    density = one.log_prob_of_pre_squash(torch.atanh(centres / scale)).exp().ravel().numpy()
    well_sampled = counts > 4000  # relative noise under ~1.6%
    assert well_sampled.sum() > 10
    np.testing.assert_allclose(empirical[well_sampled], density[well_sampled], rtol=0.06)
    # The log-probability rsample returns is the same function at the sampled points (away from |a| -> scale,
    # where the float32 action no longer tells u apart).
    inside = (actions[:1000].abs() < 0.99 * scale).ravel()
    u = torch.atanh(actions[:1000][inside] / scale)
    first = SquashedNormal(dist.mean[:1000][inside], dist.log_std[:1000][inside], scale)
    np.testing.assert_allclose(log_probs[:1000][inside].numpy(), first.log_prob_of_pre_squash(u).numpy(),
                               rtol=1e-3, atol=1e-3)


def test_log_prob_sums_over_dimensions_and_stays_finite_where_tanh_saturates():
    mean = torch.tensor([[0.1, -0.4, 12.0]])
    log_std = torch.tensor([[-0.2, 0.3, -1.0]])
    dist = SquashedNormal(mean, log_std)
    u = torch.tensor([[0.5, -1.0, 12.5]])
    total = dist.log_prob_of_pre_squash(u)
    per_dim = [SquashedNormal(mean[:, i:i + 1], log_std[:, i:i + 1]).log_prob_of_pre_squash(u[:, i:i + 1])
               for i in range(3)]
    torch.testing.assert_close(total, sum(per_dim))
    assert torch.isfinite(total).all()
    # Where tanh saturates (u = 12.5: 1 - tanh^2 is 1e-11, lost in float32), the correction is still the exact
    # one, log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u)), here in float64.
    sigma = math.exp(-1.0)
    saturated = (-0.5 * ((12.5 - 12.0) / sigma) ** 2 - math.log(sigma) - 0.5 * math.log(2 * math.pi)
                 - 2 * (math.log(2) - 12.5 - math.log1p(math.exp(-25.0))))
    assert per_dim[2].item() == pytest.approx(saturated, rel=1e-5)
    # By hand for the first dimension: log N(0.5; 0.1, e^-0.2) - log(1 - tanh(0.5)^2).
    sigma = math.exp(-0.2)
    by_hand = (-0.5 * ((0.5 - 0.1) / sigma) ** 2 - math.log(sigma) - 0.5 * math.log(2 * math.pi)
               - math.log(1 - math.tanh(0.5) ** 2))
    assert per_dim[0].item() == pytest.approx(by_hand, rel=1e-5)


def test_bounded_log_std_and_mode():
    raw = torch.tensor([-50.0, 0.0, 50.0])
    assert bounded_log_std(raw).tolist() == pytest.approx([LOG_STD_BOUNDS[0], -4.0, LOG_STD_BOUNDS[1]])
    dist = SquashedNormal(torch.tensor([[0.5]]), torch.tensor([[0.0]]), scale=2.0)
    assert dist.mode.item() == pytest.approx(2 * math.tanh(0.5))
