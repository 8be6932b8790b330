"""Where the encoder looks, the paper's Figure 9: Grad-CAM (Selvaraju et al. 2017) of the last convolution over
evaluation frames, drawn green over the frame, on one colour scale for every run compared.

    A_c     = the last conv layer's activations (after its ReLU), channel c, 35x35 on 84x84 input
    w_c     = mean_{x,y} d score / d A_c(x, y),      score = min_k Q_k(s, pi(s)) (the critic at the policy's action)
    M       = ReLU( sum_c w_c A_c ), upsampled to the frame
    overlay = (1 - alpha m) frame + alpha m green,   m = M / max over every frame of every run compared

The frames are the first run's evaluation states (its policy, its evaluation seed), and every run is shown the
same observations, so a difference in the maps is a difference of encoders, not of states.
"""

from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from srl.analysis.trained import load_trained, rollout, value
from srl.errors import UserError
from srl.nets.encoders import PixelEncoder

GREEN = np.array([0, 255, 0], dtype=np.float64)
SEPARATOR = 4


def pixel_encoder(agent):
    for module in agent.encoder.modules():
        if isinstance(module, PixelEncoder):
            return module
    return None


@contextmanager
def capture_last_conv(encoder):
    """Run ``encoder`` conv by conv (autograd's conv and ReLU, not the fused primitive) and keep the last
    activation in ``captured[0]`` with its gradient retained."""
    captured = []

    def forward(obs):
        h = encoder.normalize(obs)
        for i in range(0, len(encoder.convnet), 2):
            h = F.relu(encoder.convnet[i](h))
        h.retain_grad()
        captured.append(h)
        return h.permute(0, 2, 3, 1).reshape(h.shape[0], -1)

    encoder.forward = forward  # an instance attribute: nn.Module.__call__ finds it first
    try:
        yield captured
    finally:
        del encoder.forward


def grad_cam(trained, obs, proprio=None):
    """(N, H, W) Grad-CAM maps at the observations' resolution, unnormalised."""
    encoder = pixel_encoder(trained.agent)
    if encoder is None:
        raise UserError(f"{trained.run_dir} has no convolutional encoder (obs={trained.cfg.obs}): "
                        "pass a pixel run")
    obs = torch.as_tensor(obs)
    proprio = None if proprio is None else torch.as_tensor(proprio, dtype=torch.float32)
    with capture_last_conv(encoder) as captured:
        score = value(trained, trained.agent.encoder(obs), proprio).sum()
        score.backward()
    activations = captured[0]
    weights = activations.grad.mean(dim=(2, 3), keepdim=True)
    maps = F.relu((weights * activations).sum(1, keepdim=True))
    return F.interpolate(maps, size=obs.shape[-2:], mode="bilinear", align_corners=False)[:, 0].detach().numpy()


def overlay(frame, mask, alpha=0.7):
    blend = (1 - alpha * mask[..., None]) * frame + alpha * mask[..., None] * GREEN
    return blend.clip(0, 255).astype(np.uint8)


def heatmaps(run_dirs, out, frames=4, every=25, alpha=0.7):
    """One image: a row per run, ``frames`` frames ``every`` steps apart; returns its path and the shared scale."""
    import imageio.v3 as iio

    if frames < 1 or every < 1:
        raise UserError("srl heatmap needs --frames >= 1 and --every >= 1")
    first = load_trained(run_dirs[0])
    try:
        data = rollout(first, frames * every)
    finally:
        first.close()
    pick = np.arange(frames) * every
    obs, pictures = data["obs"][pick], data["frames"][pick]
    proprio = None if data["proprio"] is None else data["proprio"][pick]
    maps = []
    for run_dir in run_dirs:
        trained = first if Path(run_dir) == Path(run_dirs[0]) else load_trained(run_dir)
        try:
            if trained.cfg.task_name != first.cfg.task_name or trained.cfg.frame_stack != first.cfg.frame_stack:
                raise UserError(f"{run_dir} ran {trained.cfg.task_name} (frame_stack {trained.cfg.frame_stack}), "
                                f"not {first.cfg.task_name} (frame_stack {first.cfg.frame_stack}): compare runs "
                                "of one task")
            maps.append(grad_cam(trained, obs, proprio if trained.cfg.proprio else None))
        finally:
            trained.close()
    scale = max(float(m.max()) for m in maps) or 1.0  # one colour scale for every run compared
    h, w, _ = pictures[0].shape
    s = SEPARATOR
    image = np.full((s + len(maps) * (h + s), s + frames * (w + s), 3), 255, dtype=np.uint8)
    for row, run_maps in enumerate(maps):
        for col in range(frames):
            top, left = s + row * (h + s), s + col * (w + s)
            image[top:top + h, left:left + w] = overlay(pictures[col], run_maps[col] / scale, alpha)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out, image)
    return out, scale
