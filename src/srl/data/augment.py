"""DrQ-v2's random shift: replicate-pad by ``pad`` pixels, then take a random HxW window per sample.

DrQ-v2 does this with ``grid_sample`` on a shifted grid; with integer shifts and bilinear sampling that is
exactly a crop of the padded frame. We crop directly, on uint8: cheaper, and bit-exact. All stacked frames
of one sample share the shift.

On the CPU we pad once (slice copies: the edge rows and columns repeated) and stack one window per sample,
about 10x faster than one advanced-indexing gather over the batch; on other devices we gather with
clamped indices (the same as replicate padding), which is one kernel. Both draw the shifts with the same
single ``randint`` call and return the same values.
"""

import torch


def random_shift(images, pad=4, generator=None, gather=None):
    """``gather``: crop by one gather (the device path, no host round trip); None picks it off the CPU."""
    batch = images.shape[0]
    shift = torch.randint(0, 2 * pad + 1, (2, batch), device=images.device, generator=generator)
    if gather is None:
        gather = images.device.type != "cpu"
    return (_crop_clamped if gather else _crop_padded)(images, shift, pad)


def _crop_clamped(images, shift, pad):
    """One gather with indices clamped to the frame: the same as cropping the replicate-padded frame."""
    batch, channels, height, width = images.shape
    device = images.device
    shift = shift - pad
    rows = (shift[0][:, None] + torch.arange(height, device=device)).clamp_(0, height - 1)
    cols = (shift[1][:, None] + torch.arange(width, device=device)).clamp_(0, width - 1)
    samples = torch.arange(batch, device=device)[:, None, None, None]
    chans = torch.arange(channels, device=device)[None, :, None, None]
    return images[samples, chans, rows[:, None, :, None], cols[:, None, None, :]]


def replicate_pad(images, pad):
    """(B, C, H, W) -> (B, C, H+2p, W+2p), the edge rows and columns repeated (F.pad 'replicate' on any dtype)."""
    batch, channels, height, width = images.shape
    padded = images.new_empty((batch, channels, height + 2 * pad, width + 2 * pad))
    inner = padded[:, :, :, pad:pad + width]
    inner[:, :, pad:pad + height] = images
    inner[:, :, :pad] = images[:, :, :1]
    inner[:, :, pad + height:] = images[:, :, -1:]
    padded[:, :, :, :pad] = padded[:, :, :, pad:pad + 1]
    padded[:, :, :, pad + width:] = padded[:, :, :, pad + width - 1:pad + width]
    return padded


def _crop_padded(images, shift, pad):
    batch, channels, height, width = images.shape
    if batch == 0:
        return images.new_empty((0, channels, height, width))
    padded = replicate_pad(images, pad)
    windows = [padded[i, :, dy:dy + height, dx:dx + width] for i, (dy, dx) in enumerate(zip(*shift.tolist()))]
    return torch.stack(windows)
