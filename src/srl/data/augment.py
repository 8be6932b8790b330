"""DrQ-v2's random shift: replicate-pad by ``pad`` pixels, then take a random HxW window per sample.

DrQ-v2 does this with ``grid_sample`` on a shifted grid; with integer shifts and bilinear sampling that is
exactly a crop of the padded frame. We crop directly, clamping indices instead of padding (the same as
replicate padding), on uint8: cheaper, and bit-exact. All stacked frames of one sample share the shift.
"""

import torch


def random_shift(images, pad=4, generator=None):
    batch, channels, height, width = images.shape
    device = images.device
    shift = torch.randint(0, 2 * pad + 1, (2, batch), device=device, generator=generator) - pad
    rows = (shift[0][:, None] + torch.arange(height, device=device)).clamp_(0, height - 1)
    cols = (shift[1][:, None] + torch.arange(width, device=device)).clamp_(0, width - 1)
    samples = torch.arange(batch, device=device)[:, None, None, None]
    chans = torch.arange(channels, device=device)[None, :, None, None]
    return images[samples, chans, rows[:, None, :, None], cols[:, None, None, :]]
