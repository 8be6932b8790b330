"""Figures 8 and 9 from trained runs: the closest latent pairs against brute force, Grad-CAM against a hand
computation through the conv stack, the images' sizes, one colour scale across runs, and bad input."""

import subprocess
import sys

import numpy as np
import pytest
import torch

from srl.analysis.heatmap import grad_cam, heatmaps
from srl.analysis.similarity import SEPARATOR, closest_pairs, similarity
from srl.analysis.trained import load_trained, rollout, value
from srl.config import load_config
from srl.errors import UserError
from srl.training.trainer import Trainer


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two tiny trained pixel runs of one task (DrQ-v2 and SRL), and an SRL run on states."""
    from conftest import TINY

    root = tmp_path_factory.mktemp("runs")
    made = {}
    for agent, extra in (("drqv2", []), ("srl", []), ("srl_states", ["obs=states", "frame_stack=1"])):
        # At the suites' 84 pixels: the figures' sizes below follow from it.
        overrides = TINY + ["image_size=84", f"runs_dir={root}", f"agent={agent.split('_')[0]}", "num_train_frames=200",
                            *extra, f"experiment={agent}"]
        made[agent] = Trainer(load_config(overrides), quiet=True).run()
    return made


def test_closest_pairs_against_brute_force():
    z = torch.randn(60, 5, generator=torch.Generator().manual_seed(0))
    found = closest_pairs(z, gap=20, k=4)
    brute = sorted((float(torch.dist(z[i], z[j])), i, j) for i in range(60) for j in range(60) if j - i >= 20)
    assert [(i, j) for i, j, _ in found] == [(i, j) for _, i, j in brute[:4]]
    assert [d for *_, d in found] == pytest.approx([d for d, *_ in brute[:4]])
    with pytest.raises(UserError, match="leave no pair 60 or more steps apart"):
        closest_pairs(z, gap=60, k=1)


@pytest.mark.slow
def test_similarity_image_and_pairs_from_a_trained_run(runs, tmp_path):
    import imageio.v3 as iio

    out, pairs = similarity(runs["srl"], tmp_path / "sim.png", states=120, gap=50, pairs=3)
    image = iio.imread(out)
    s = SEPARATOR
    assert image.shape == (s + 3 * (84 + s), s + 2 * (84 + s), 3)
    assert all(j - i >= 50 for i, j, _ in pairs) and [d for *_, d in pairs] == sorted(d for *_, d in pairs)
    assert (tmp_path / "sim.csv").read_text().splitlines()[0] == "i,j,latent_distance"
    trained = load_trained(runs["srl"])  # the tile of the first pair is the newest frame of that state
    try:
        frames = rollout(trained, 120)["frames"]
    finally:
        trained.close()
    i, j, _ = pairs[0]
    assert np.array_equal(image[s:s + 84, s:s + 84], frames[i])
    assert np.array_equal(image[s:s + 84, 2 * s + 84:2 * s + 168], frames[j])
    on_states = similarity(runs["srl_states"], tmp_path / "states.png", states=60, gap=30, pairs=1)[0]
    assert iio.imread(on_states).shape == (s + 84 + s, s + 2 * (84 + s), 3)  # dm_control renders the state


@pytest.mark.slow
def test_grad_cam_is_the_gradient_weighted_last_activation(runs):
    trained = load_trained(runs["drqv2"])
    try:
        obs = rollout(trained, 3)["obs"]
        maps = grad_cam(trained, obs)
        encoder, x = trained.agent.encoder, torch.as_tensor(obs)
        h = encoder.normalize(x)
        for layer in encoder.convnet:
            h = layer(h) if isinstance(layer, torch.nn.Conv2d) else torch.relu(h)
        h = h.detach().requires_grad_(True)
        value(trained, h.permute(0, 2, 3, 1).reshape(len(obs), -1)).sum().backward()
        by_hand = torch.relu((h.grad.mean((2, 3), keepdim=True) * h).sum(1, keepdim=True))
        by_hand = torch.nn.functional.interpolate(by_hand, size=(84, 84), mode="bilinear", align_corners=False)
        assert maps.shape == (3, 84, 84) and np.allclose(maps, by_hand[:, 0].detach().numpy(), atol=1e-6)
    finally:
        trained.close()


@pytest.mark.slow
def test_heatmaps_share_one_scale_and_need_one_pixel_task(runs, tmp_path):
    import imageio.v3 as iio

    out, scale = heatmaps([runs["drqv2"], runs["srl"]], tmp_path / "heat.png", frames=3, every=10)
    s = SEPARATOR
    assert iio.imread(out).shape == (s + 2 * (84 + s), s + 3 * (84 + s), 3)
    alone = [heatmaps([run], tmp_path / f"{i}.png", frames=3, every=10)[1] for i, run in enumerate(
        (runs["drqv2"], runs["srl"]))]
    assert scale == pytest.approx(max(alone))  # the shared scale is the largest of the runs' own
    with pytest.raises(UserError, match="has no convolutional encoder"):
        heatmaps([runs["srl_states"]], tmp_path / "x.png")


@pytest.mark.slow
def test_the_commands_and_their_sentences(runs, tmp_path, capsys):
    from conftest import cli_here

    def srl(*args):
        return subprocess.run([sys.executable, "-m", "srl.cli", *args], capture_output=True, text=True)

    import imageio.v3 as iio

    s = SEPARATOR
    done = cli_here(capsys, "similarity", str(runs["drqv2"]), "--states", "80", "--gap", "40", "--pairs", "2")
    assert done.returncode == 0 and (runs["drqv2"] / "similarity.png").is_file(), done.stderr
    assert done.stdout.count("latent distance") == 2
    assert iio.imread(runs["drqv2"] / "similarity.png").shape == (s + 2 * (84 + s), s + 2 * (84 + s), 3)  # 2 pairs
    done = cli_here(capsys, "heatmap", str(runs["drqv2"]), str(runs["srl"]), "--frames", "2", "--every", "5")
    assert done.returncode == 0 and (runs["drqv2"] / "heatmap.png").is_file(), done.stderr
    assert iio.imread(runs["drqv2"] / "heatmap.png").shape == (s + 2 * (84 + s), s + 2 * (84 + s), 3)  # 2 runs x 2
    failed = srl("heatmap", str(runs["drqv2"]), str(runs["srl_states"]))
    assert failed.returncode == 2 and failed.stderr.count("\n") == 1 and "compare runs of one task" in failed.stderr
    with pytest.raises(UserError, match="is not a run directory"):
        load_trained(tmp_path)
    (runs["srl"] / "checkpoint.pt").rename(tmp_path / "moved.pt")
    try:
        with pytest.raises(UserError, match="has no checkpoint.pt"):
            load_trained(runs["srl"])
    finally:
        (tmp_path / "moved.pt").rename(runs["srl"] / "checkpoint.pt")
