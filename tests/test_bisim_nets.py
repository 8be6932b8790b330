import torch

from srl.nets.latent_model import SIGMA_MAX, SIGMA_MIN, LatentModel
from srl.nets.noise import NoiseNetwork


def test_noise_network_is_symmetric_and_positive():
    torch.manual_seed(0)
    f = NoiseNetwork(50)
    z_i, z_j = torch.randn(128, 50) * 3, torch.randn(128, 50) * 3
    assert torch.equal(f(z_i, z_j), f(z_j, z_i))
    assert (f(z_i, z_j) > 0).all() and f(z_i, z_j).shape == (128,)
    assert not torch.allclose(f(z_i, z_j), f(z_i, z_i))  # it depends on the pair


def test_latent_models():
    torch.manual_seed(0)
    z, a = torch.randn(32, 50), torch.rand(32, 6) * 2 - 1
    mu, sigma = LatentModel(50, 6)(z, a)
    assert mu.shape == (32, 50) and torch.equal(sigma, torch.zeros_like(mu))
    mu, sigma = LatentModel(50, 6, probabilistic=True)(z, a)
    assert ((sigma >= SIGMA_MIN) & (sigma <= SIGMA_MAX)).all() and sigma.std() > 0
