import torch
import torch.nn.functional as F

from srl.data.augment import _crop_clamped, _crop_padded, random_shift


def drqv2_random_shift(x, shifts, pad=4):
    """DrQ-v2's RandomShiftsAug, with the integer shifts given instead of drawn."""
    n, _, h, w = x.shape
    x = F.pad(x, (pad,) * 4, "replicate")
    eps = 1.0 / (h + 2 * pad)
    arange = torch.linspace(-1.0 + eps, 1.0 - eps, h + 2 * pad)[:h]
    arange = arange.unsqueeze(0).repeat(h, 1).unsqueeze(2)
    base_grid = torch.cat([arange, arange.transpose(1, 0)], dim=2).unsqueeze(0).repeat(n, 1, 1, 1)
    grid = base_grid + shifts.float().view(n, 1, 1, 2) * 2.0 / (h + 2 * pad)
    return F.grid_sample(x, grid, padding_mode="zeros", align_corners=False)


def test_shift_is_a_crop_of_the_replicate_padded_frame():
    images = torch.randint(0, 256, (16, 9, 84, 84), dtype=torch.uint8)
    generator = torch.Generator().manual_seed(0)
    out = random_shift(images, generator=generator)
    shifts = torch.randint(0, 9, (2, 16), generator=torch.Generator().manual_seed(0))
    padded = F.pad(images.float(), (4,) * 4, mode="replicate")
    for i in range(16):
        dy, dx = shifts[0, i], shifts[1, i]
        assert torch.equal(out[i].float(), padded[i, :, dy:dy + 84, dx:dx + 84])
    assert out.dtype == torch.uint8


def test_shift_equals_drqv2_grid_sample():
    images = torch.randint(0, 256, (8, 9, 84, 84), dtype=torch.uint8)
    out = random_shift(images, generator=torch.Generator().manual_seed(1))
    shifts = torch.randint(0, 9, (2, 8), generator=torch.Generator().manual_seed(1))
    reference = drqv2_random_shift(images.float(), torch.stack([shifts[1], shifts[0]], dim=1))
    # grid_sample interpolates in float: equal up to rounding, far below one grey level.
    assert (out.float() - reference).abs().max() < 0.05


def test_all_stacked_frames_share_the_shift_and_samples_differ():
    frame = torch.randint(0, 256, (1, 3, 84, 84), dtype=torch.uint8)
    images = frame.repeat(64, 3, 1, 1)
    out = random_shift(images, generator=torch.Generator().manual_seed(2))
    assert torch.equal(out[:, :3], out[:, 3:6]) and torch.equal(out[:, 3:6], out[:, 6:])
    assert len({bytes(o.numpy()) for o in out}) > 10


def test_the_gpu_gather_and_the_cpu_slices_give_the_same_crops():
    images = torch.randint(0, 256, (32, 9, 84, 84), dtype=torch.uint8)
    shift = torch.randint(0, 9, (2, 32), generator=torch.Generator().manual_seed(4))
    assert torch.equal(_crop_clamped(images, shift, 4), _crop_padded(images, shift, 4))
