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


def test_the_latent_model_is_dbcs_layers_written_out():
    """Linear -> LayerNorm -> ReLU -> Linear for the mean; sigma = 1e-4 + (10 - 1e-4) sigmoid(Linear) (DBC's
    ProbabilisticTransitionModel), on the concatenation [z, a]."""
    torch.manual_seed(1)
    model = LatentModel(8, 2, hidden_dim=16, probabilistic=True)
    with torch.no_grad():  # a LayerNorm with its own scale and shift, so that they are read
        model.trunk[1].weight.uniform_(0.5, 1.5)
        model.trunk[1].bias.uniform_(-0.5, 0.5)
    z, a = torch.randn(5, 8), torch.rand(5, 2) * 2 - 1
    mu, sigma = model(z, a)

    def linear(layer, x):
        return x @ layer.weight.T.double() + layer.bias.double()

    x = torch.cat([z, a], -1).double()
    pre = linear(model.trunk[0], x)
    normed = (pre - pre.mean(-1, keepdim=True)) / torch.sqrt(pre.var(-1, unbiased=False, keepdim=True) + 1e-5)
    hidden = torch.relu(normed * model.trunk[1].weight.double() + model.trunk[1].bias.double())
    assert (hidden == 0).any() and (hidden > 0).any()
    torch.testing.assert_close(mu.double(), linear(model.mu, hidden), rtol=1e-5, atol=1e-6)
    expected_sigma = 1e-4 + (10 - 1e-4) / (1 + torch.exp(-linear(model.sigma, hidden)))
    torch.testing.assert_close(sigma.double(), expected_sigma, rtol=1e-5, atol=1e-6)
    assert SIGMA_MIN == 1e-4 and SIGMA_MAX == 10.0
