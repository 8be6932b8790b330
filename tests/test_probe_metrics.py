"""The probes on synthetic latents whose answers are known."""

import math

import numpy as np
import pytest

from srl.probe.metrics import alignment, effective_rank, ridge_r2, sample_pairs, saturation, spread

rng = np.random.default_rng(0)
STATE = rng.normal(size=(400, 4))


def test_a_latent_that_is_the_state_gives_r2_near_one_and_noise_near_zero():
    mixed = STATE @ rng.normal(size=(4, 16)) + 0.01 * rng.normal(size=(400, 16))  # a linear embedding
    assert ridge_r2(mixed, STATE) > 0.99
    assert abs(ridge_r2(rng.normal(size=(400, 16)), STATE)) < 0.05
    half = np.concatenate([STATE[:, :2], rng.normal(size=(400, 6))], axis=1)  # two of four dimensions kept
    assert ridge_r2(half, STATE) == pytest.approx(0.5, abs=0.05)
    constant = np.concatenate([STATE, np.ones((400, 1))], axis=1)
    assert ridge_r2(STATE, constant) > 0.99  # a constant column has no R^2 and is left out
    assert math.isnan(ridge_r2(STATE, np.ones((400, 2))))


def test_effective_rank_counts_the_directions_in_use():
    basis = np.linalg.qr(rng.normal(size=(32, 32)))[0]
    for k in (1, 3, 8):
        latent = rng.normal(size=(2000, k)) @ basis[:k]  # rank k, isotropic in its span
        assert effective_rank(latent) == pytest.approx(k, rel=0.1)
    assert effective_rank(np.ones((50, 8))) == 1.0


def test_spread_saturation_and_alignment():
    pairs = sample_pairs(400, 5000)
    assert (pairs[0] != pairs[1]).all()
    assert spread(np.ones((400, 5)) * 3.0, pairs) == 0.0
    assert spread(STATE, pairs) > 0.5
    planted = np.tanh(rng.normal(size=(400, 10)))
    planted[:, :3] = 0.999  # three saturated units of ten
    assert saturation(planted) == pytest.approx(0.3 + 0.7 * (np.abs(planted[:, 3:]) > 0.99).mean(), abs=1e-9)
    assert alignment(2.0 * STATE / STATE.std(0), STATE, pairs) == pytest.approx(1.0)  # the same order of distances
    assert abs(alignment(rng.normal(size=(400, 4)), STATE, pairs)) < 0.1
    value = STATE[:, 0]
    assert alignment(value[:, None], value, pairs) == pytest.approx(1.0)
    assert math.isnan(alignment(np.ones((400, 2)), STATE, pairs))
