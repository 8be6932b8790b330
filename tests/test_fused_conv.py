"""The fused conv + ReLU of the pixel encoder against the plain ``relu(conv(x))`` it stands in for.

Every CPU pixel run goes through the fused op and its hand-written backward; the agent tests compare runs
that both take it, so only a comparison with autograd's own conv and ReLU can catch a wrong gradient.
"""

import pytest
import torch
import torch.nn as nn
import torch.nn.functional as F

from srl.nets.encoders import PixelEncoder
from srl.nets.fused_conv import conv_relu, probe_fused_conv, probe_fused_conv_bf16

pytestmark = pytest.mark.skipif(not probe_fused_conv(), reason="this torch has no oneDNN conv with a ReLU post-op")


def both_ways(conv, x, dtype=None):
    """(output, grad of x, grad of weight, grad of bias) of the fused path and of the plain one."""
    results = []
    for fused in (True, False):
        conv.zero_grad()
        xi = x.detach().clone().requires_grad_(True)
        with torch.autocast("cpu", dtype=dtype or torch.bfloat16, enabled=dtype is not None):
            out = conv_relu(conv, xi) if fused else F.relu(conv(xi))
        if fused:  # the test is of the fused op: make sure it ran
            assert type(out.grad_fn).__name__ == "_ConvReLUBackward"
        # a fixed, uneven upstream gradient, so that every output unit's weight shows in the weight gradient
        upstream = torch.linspace(-1, 1, out.numel()).reshape(out.shape).to(out.dtype)
        (out * upstream).sum().backward()
        results.append((out.detach().float(), xi.grad.float(), conv.weight.grad.clone(), conv.bias.grad.clone()))
    return results


def channels_last(shape, generator):
    return torch.randn(*shape, generator=generator).contiguous(memory_format=torch.channels_last)


@pytest.mark.parametrize("stride", [1, 2])
def test_the_fused_conv_and_its_backward_match_autograds_conv_and_relu_in_fp32(stride):
    generator = torch.Generator().manual_seed(stride)
    conv = nn.Conv2d(9, 32, 3, stride=stride).to(memory_format=torch.channels_last)
    x = channels_last((4, 9, 21, 21), generator)
    (fused, *fused_grads), (plain, *plain_grads) = both_ways(conv, x)
    assert torch.equal(fused, plain)  # the same bits forward: oneDNN applies the ReLU to the same accumulator
    assert (plain == 0).float().mean() > 0.2  # the ReLU clips a fair share, so its mask is tested
    for name, got, want in zip(("input", "weight", "bias"), fused_grads, plain_grads):
        assert want.abs().max() > 0, name
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5, msg=f"grad of the {name}")


@pytest.mark.skipif(not probe_fused_conv_bf16(), reason="oneDNN's bf16 conv needs AVX-512 or AVX-NE-CONVERT")
def test_the_fused_conv_under_bf16_autocast_matches_autocasts_conv_and_relu():
    generator = torch.Generator().manual_seed(7)
    conv = nn.Conv2d(32, 32, 3).to(memory_format=torch.channels_last)
    x = channels_last((4, 32, 15, 15), generator)
    (fused, *fused_grads), (plain, *plain_grads) = both_ways(conv, x, dtype=torch.bfloat16)
    torch.testing.assert_close(fused, plain, rtol=2e-2, atol=2e-2)
    for name, got, want in zip(("input", "weight", "bias"), fused_grads, plain_grads):
        scale = want.abs().max()
        assert scale > 0, name
        assert (got - want).abs().max() <= 2e-2 * scale, f"grad of the {name}"


def test_the_pixel_encoder_and_its_gradients_match_a_plain_conv_relu_stack():
    torch.manual_seed(0)
    encoder = PixelEncoder((9, 84, 84))
    obs = torch.randint(0, 256, (3, 9, 84, 84), dtype=torch.uint8)
    h = encoder(obs)
    (h * torch.linspace(-1, 1, h.shape[1])).sum().backward()
    fused_grads = [p.grad.clone() for p in encoder.parameters()]
    encoder.zero_grad()

    x = obs.float() / 255.0 - 0.5
    for i in range(0, len(encoder.convnet), 2):
        x = F.relu(F.conv2d(x, encoder.convnet[i].weight, encoder.convnet[i].bias,
                            stride=encoder.convnet[i].stride))
    plain = x.permute(0, 2, 3, 1).reshape(x.shape[0], -1)
    (plain * torch.linspace(-1, 1, plain.shape[1])).sum().backward()
    torch.testing.assert_close(h, plain, rtol=1e-5, atol=1e-6)
    for got, param in zip(fused_grads, encoder.parameters()):
        torch.testing.assert_close(got, param.grad, rtol=1e-4, atol=1e-6)
