"""Conv + ReLU as one oneDNN primitive on the CPU: the same bits as ``relu(conv(x))``, one pass fewer.

A speed detail of the pixel encoder, kept apart so the encoder reads as DrQ-v2's. It uses PyTorch's
private ``mkldnn._convolution_pointwise`` op, probed once (it must exist and match conv-then-ReLU bit for
bit); anywhere else, or if the probe fails, the plain ``F.relu(conv(x))`` runs. Forward hooks on the
Conv2d modules do not fire on the fused path.
"""

import torch
import torch.nn.functional as F


def conv_relu(conv, x):
    """``relu(conv(x))``, under autocast as well, fused into one oneDNN primitive for CPU tensors.

    The fused forward gives the same bits as conv then ReLU (oneDNN applies the post-op to the same
    accumulator) and saves a pass over the activation, which in bf16 costs as much as the conv itself.
    The backward is autograd's own: ``threshold_backward`` on the output, then ``convolution_backward``.
    """
    dtype = _autocast_dtype() if x.device.type == "cpu" else None
    if not (x.device.type == "cpu" and dtype in (None, torch.bfloat16) and torch.backends.mkldnn.enabled
            and probe_fused_conv() and (dtype is None or probe_fused_conv_bf16())
            and conv.padding_mode == "zeros" and isinstance(conv.padding, tuple)):
        return F.relu(conv(x), inplace=True)
    weight, bias = conv.weight, conv.bias
    if dtype is not None:  # what autocast does to conv2d's floating inputs
        x, weight = _cast(x, dtype), _cast(weight, dtype)
        bias = None if bias is None else _cast(bias, dtype)
    if x.dtype != weight.dtype or x.dtype not in (torch.float32, torch.bfloat16):
        return F.relu(conv(x), inplace=True)
    return _ConvReLU.apply(x, weight, bias, conv.stride, conv.padding, conv.dilation, conv.groups)


class _ConvReLU(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, weight, bias, stride, padding, dilation, groups):
        out = torch.ops.mkldnn._convolution_pointwise(x, weight, bias, list(padding), list(stride), list(dilation),
                                                      groups, "relu", [], "")
        ctx.save_for_backward(x, weight, out)
        ctx.conv_args = (None if bias is None else [bias.shape[0]], list(stride), list(padding), list(dilation),
                         groups)
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_out):
        x, weight, out = ctx.saved_tensors
        bias_sizes, stride, padding, dilation, groups = ctx.conv_args
        grad = torch.ops.aten.threshold_backward(grad_out, out, 0)
        mask = [ctx.needs_input_grad[0], ctx.needs_input_grad[1], bias_sizes is not None and ctx.needs_input_grad[2]]
        grad_x, grad_w, grad_b = torch.ops.aten.convolution_backward(
            grad, x, weight, bias_sizes, stride, padding, dilation, False, [0] * len(stride), groups, mask)
        return grad_x, grad_w, grad_b, None, None, None, None


def _cast(tensor, dtype):
    return tensor.to(dtype) if tensor.is_floating_point() and tensor.dtype != torch.float64 else tensor


def _autocast_dtype():
    if hasattr(torch, "get_autocast_dtype"):  # torch >= 2.4
        return torch.get_autocast_dtype("cpu") if torch.is_autocast_enabled("cpu") else None
    return torch.get_autocast_cpu_dtype() if torch.is_autocast_cpu_enabled() else None


_FUSED = None


def probe_fused_conv():
    """Whether this torch has oneDNN's conv with a ReLU post-op, giving conv-then-ReLU's bits (checked once)."""
    global _FUSED
    if _FUSED is None:
        _FUSED = False
        try:
            if torch.backends.mkldnn.is_available():
                with torch.autocast("cpu", enabled=False), torch.no_grad():
                    generator = torch.Generator().manual_seed(0)
                    x = torch.randn(2, 3, 9, 9, generator=generator).contiguous(memory_format=torch.channels_last)
                    w = torch.randn(4, 3, 3, 3, generator=generator).contiguous(memory_format=torch.channels_last)
                    b = torch.randn(4, generator=generator)
                    out = torch.ops.mkldnn._convolution_pointwise(x, w, b, [0, 0], [2, 2], [1, 1], 1, "relu", [], "")
                    _FUSED = torch.equal(out, F.conv2d(x, w, b, stride=2).relu())
        except (AttributeError, RuntimeError, NotImplementedError):
            pass
    return _FUSED


_FUSED_BF16 = None


def probe_fused_conv_bf16():
    """Whether the fused op runs in bf16 here: oneDNN's bf16 path needs AVX-512 (BW, VL, DQ) or AVX-NE-CONVERT,
    which many CPUs lack (the plain conv then runs bf16 by another kernel). Checked once."""
    global _FUSED_BF16
    if _FUSED_BF16 is None:
        try:
            with torch.autocast("cpu", enabled=False), torch.no_grad():
                x = torch.zeros(1, 3, 9, 9, dtype=torch.bfloat16).contiguous(memory_format=torch.channels_last)
                w = torch.zeros(4, 3, 3, 3, dtype=torch.bfloat16).contiguous(memory_format=torch.channels_last)
                torch.ops.mkldnn._convolution_pointwise(x, w, None, [0, 0], [2, 2], [1, 1], 1, "relu", [], "")
            _FUSED_BF16 = True
        except (AttributeError, RuntimeError, NotImplementedError):
            _FUSED_BF16 = False
    return _FUSED_BF16


def _register_flop_formula():
    """Count the fused conv in ``torch.utils.flop_counter.FlopCounterMode`` as the conv it is (it knows aten's)."""
    try:
        from torch.utils.flop_counter import conv_flop_count, register_flop_formula

        @register_flop_formula(torch.ops.mkldnn._convolution_pointwise)
        def _conv_pointwise_flop(x_shape, second_shape, third_shape, *args, out_shape=None, **kwargs):
            # default: (X, W, B, ...); binary: (X, other, W, B, ...)
            binary = third_shape is not None and len(third_shape) == len(x_shape)
            return conv_flop_count(x_shape, third_shape if binary else second_shape, out_shape, transposed=False)
    except (ImportError, AttributeError, RuntimeError, ValueError):  # no flop counter, or torch counts it already
        pass


_register_flop_formula()
