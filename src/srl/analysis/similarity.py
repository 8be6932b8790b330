"""Latent behavioural similarity, the paper's Figure 8 (appendix D.1): which evaluation states, far apart in
time, does the trained encoder put closest together?

    z_i = phi(s_i), i < n (n = 500 consecutive evaluation states of the trained policy)
    d_ij = ||z_i - z_j||_2 over the pairs with |i - j| >= gap (250): the k smallest, side by side

phi is the representation the objectives shape (the critic trunk's output on DrQ-v2, the encoder's on SAC), so
SRL, DBC and DrQ-v2 runs compare on the same footing. The image has a row per pair: s_i | s_j.
"""

import csv
from pathlib import Path

import numpy as np
import torch

from srl.analysis.trained import features, load_trained, rollout
from srl.errors import UserError

SEPARATOR = 4  # pixels between and around the tiles


def closest_pairs(z, gap, k):
    """The k pairs (i, j), i < j - gap + 1, with the smallest distance, nearest first: [(i, j, d_ij)]."""
    z = torch.as_tensor(z, dtype=torch.float64)
    n = len(z)
    if n <= gap:
        raise UserError(f"{n} states leave no pair {gap} or more steps apart: pass more --states or a smaller --gap")
    distances = torch.cdist(z, z)
    i, j = torch.triu_indices(n, n, offset=gap)
    d = distances[i, j]
    order = torch.argsort(d, stable=True)[:k]
    return [(int(i[o]), int(j[o]), float(d[o])) for o in order]


def tile_pairs(frames, pairs):
    """One uint8 image: a row per pair, the two frames side by side on a white ground."""
    h, w, _ = frames[0].shape
    s = SEPARATOR
    image = np.full((s + len(pairs) * (h + s), s + 2 * (w + s), 3), 255, dtype=np.uint8)
    for row, (i, j, _) in enumerate(pairs):
        top = s + row * (h + s)
        image[top:top + h, s:s + w] = frames[i]
        image[top:top + h, 2 * s + w:2 * s + 2 * w] = frames[j]
    return image


def similarity(run_dir, out=None, states=500, gap=250, pairs=5, render_size=84):
    """Writes ``similarity.png`` and ``similarity.csv`` (i, j, distance) into the run directory (or ``out``);
    returns the image path and the pairs."""
    import imageio.v3 as iio

    if states < 2 or gap < 1 or pairs < 1:
        raise UserError("srl similarity needs --states >= 2, --gap >= 1 and --pairs >= 1")
    trained = load_trained(run_dir)
    try:
        data = rollout(trained, states, render_size)
        with torch.no_grad():
            z = features(trained, data["obs"])
    finally:
        trained.close()
    found = closest_pairs(z, gap, pairs)
    out = Path(out) if out else Path(run_dir) / "similarity.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out, tile_pairs(data["frames"], found))
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["i", "j", "latent_distance"])
        writer.writerows(found)
    return out, found
