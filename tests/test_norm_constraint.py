"""Kemertas et al.'s norm constraint, intrinsic reward and inverse-dynamics loss against hand computations."""

import pytest
import torch

from srl.bisim.norm import InverseDynamics, intrinsic_reward, max_norm, project_to_ball


def test_radius_and_projection():
    assert max_norm() == pytest.approx(50.0)
    assert max_norm(2.0, 0.9) == pytest.approx(10.0)
    with pytest.raises(ValueError, match="c_T=1.0 must lie in"):
        max_norm(1.0, 1.0)
    z = torch.tensor([[3.0, 4.0], [30.0, 40.0], [0.0, 0.0], [-6.0, 8.0]])
    projected = project_to_ball(z, 10.0)
    # norms 5, 50, 0, 10: only the second lies outside and goes to (6, 8), same direction, norm 10
    torch.testing.assert_close(projected, torch.tensor([[3.0, 4.0], [6.0, 8.0], [0.0, 0.0], [-6.0, 8.0]]))
    big = torch.randn(100, 50) * 30
    assert project_to_ball(big, 50.0).norm(dim=-1).max() <= 50.0 + 1e-4
    # The projection passes gradients (it is applied to the encoder output inside the losses).
    z = torch.tensor([[30.0, 40.0]], requires_grad=True)
    project_to_ball(z, 10.0).sum().backward()
    # d/dz of 10 (z_1 + z_2) / |z| at (30, 40): 10 ((1, 1) / 50 - 70 (30, 40) / 50^3) = (0.032, -0.024)
    torch.testing.assert_close(z.grad, torch.tensor([[0.032, -0.024]]))
    inside = torch.tensor([[3.0, 4.0]], requires_grad=True)
    project_to_ball(inside, 10.0).sum().backward()
    torch.testing.assert_close(inside.grad, torch.ones(1, 2))  # the identity inside the ball


def test_intrinsic_reward_clips_the_mean_squared_error_then_halves_it_as_their_code():
    predicted = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.1, -0.1]])
    actual = torch.tensor([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    # mean squared errors 0, 0.5, 0.01. Theirs, 0.5 * mse.clamp(max=0.1): 0, 0.05, 0.005 (at most clip / 2).
    torch.testing.assert_close(intrinsic_reward(predicted, actual, clip=0.1), torch.tensor([0.0, 0.05, 0.005]))
    # The order srl had before (extras.ir_order=half_then_clip): min(0.5 * mse, 0.1), capped at twice theirs.
    torch.testing.assert_close(intrinsic_reward(predicted, actual, clip=0.1, order="half_then_clip"),
                               torch.tensor([0.0, 0.1, 0.005]))


def test_inverse_dynamics_loss_by_hand_and_its_gradients_reach_both_latents():
    torch.manual_seed(0)
    model = InverseDynamics(4, 2)
    z, z_next = torch.randn(8, 4, requires_grad=True), torch.randn(8, 4, requires_grad=True)
    action = torch.rand(8, 2) * 2 - 1
    loss = model.loss(z, z_next, action)
    by_hand = (action - model.net(torch.cat([z, z_next], -1))).abs().sum() / 16
    torch.testing.assert_close(loss, by_hand)
    loss.backward()
    assert z.grad.abs().sum() > 0 and z_next.grad.abs().sum() > 0
