"""Distracting backgrounds for pixel observations, made here or read from the user's folder (nothing downloaded).

* ``shapes``: coloured discs and squares gliding over a plain colour, bouncing off the frame's edges.
* ``noise``: fresh uniform RGB noise every frame.
* ``video``: the frames of every image or video in ``background_dir`` that imageio reads; an image stays for
  the whole episode, a video plays from a random frame.

:class:`Background` draws an episode's parameters (colours, paths, which clip and where it starts) from its
own generator at every reset, and a frame is a function of those and the step: rendering a frame twice, or at
another size for a video, does not move the stream. Which pixels get the background is the environment's
business (``srl/envs/dmc.py`` uses the segmentation render).
"""

from pathlib import Path

import numpy as np

KINDS = ("none", "shapes", "noise", "video")
NUM_SHAPES = 8
MAX_VIDEO_FRAMES = 5000  # frames kept of a background_dir, about 100 MB at 84 px
SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".gif", ".tif", ".tiff", ".webp", ".mp4", ".avi", ".mov", ".mkv",
            ".webm"}


class Background:
    def __init__(self, kind, seed, size=84, folder=""):
        if kind not in KINDS[1:]:
            raise ValueError(f"background={kind} is not one of {', '.join(KINDS)}")
        self.kind, self.size = kind, size
        self.clips = read_clips(folder, size) if kind == "video" else None
        self._episode = None
        self.seed(seed)

    def seed(self, seed):
        # The third child of the seed: the task has the seed itself and the distractor dimensions the second.
        self.rng = np.random.default_rng(None if seed is None else np.random.SeedSequence(seed, spawn_key=(2,)))

    def reset(self):
        rng = self.rng
        if self.kind == "shapes":
            self._episode = dict(base=rng.integers(0, 256, 3), colours=rng.integers(0, 256, (NUM_SHAPES, 3)),
                                 start=rng.uniform(0, 1, (NUM_SHAPES, 2)),
                                 velocity=rng.uniform(-0.03, 0.03, (NUM_SHAPES, 2)),
                                 radius=rng.uniform(0.06, 0.2, NUM_SHAPES), square=rng.random(NUM_SHAPES) < 0.5)
        elif self.kind == "noise":
            self._episode = dict(key=int(rng.integers(2 ** 63)))
        else:
            clip = int(rng.integers(len(self.clips)))
            self._episode = dict(clip=clip, start=int(rng.integers(len(self.clips[clip]))))

    def frame(self, step, size):
        """The background at agent step ``step`` of the episode, (size, size, 3) uint8."""
        episode = self._episode
        if self.kind == "shapes":
            return _shapes(episode, step, size)
        if self.kind == "noise":
            return np.random.default_rng((episode["key"], step)).integers(0, 256, (size, size, 3), np.uint8)
        clip = self.clips[episode["clip"]]
        return resize(clip[(episode["start"] + step) % len(clip)], size)

    # Checkpoints fall between episodes, where the next reset redraws everything: the generator is all the state.
    def get_state(self):
        return self.rng.bit_generator.state

    def set_state(self, state):
        self.rng.bit_generator.state = state


def _shapes(episode, step, size):
    # Positions bounce between the edges: a triangle wave of the straight-line path.
    centres = (episode["start"] + step * episode["velocity"]) % 2.0
    centres = np.where(centres > 1.0, 2.0 - centres, centres) * size
    frame = np.empty((size, size, 3), np.uint8)
    frame[:] = episode["base"]
    grid = np.arange(size) + 0.5
    for (cx, cy), radius, square, colour in zip(centres, episode["radius"] * size, episode["square"],
                                                episode["colours"]):
        dx, dy = np.abs(grid[None, :] - cx), np.abs(grid[:, None] - cy)
        inside = np.maximum(dx, dy) <= radius if square else dx ** 2 + dy ** 2 <= radius ** 2
        frame[inside] = colour
    return frame


def resize(image, size):
    """Nearest-neighbour resize to (size, size, 3); enough for a background, and needs no image library."""
    rows = np.arange(size) * image.shape[0] // size
    cols = np.arange(size) * image.shape[1] // size
    return image[rows[:, None], cols[None, :]]


def read_clips(folder, size):
    """Every readable image (one frame) and video under ``folder``, by name, resized to ``size``."""
    import imageio.v3 as iio

    root = Path(folder).expanduser()
    if not folder or not root.is_dir():
        raise ValueError(f"background=video reads background_dir, and {folder!r} is not a folder")
    paths = sorted(p for p in root.rglob("*") if p.suffix.lower() in SUFFIXES)
    clips, kept = [], 0
    for path in paths:
        try:
            frames = iio.imread(path, index=None)
        except Exception as error:  # imageio raises what its plugin raises; the file's name is what helps
            raise ValueError(f"background_dir: imageio cannot read {path} ({type(error).__name__})") from None
        if frames.ndim == 2 or (frames.ndim == 3 and frames.shape[-1] in (3, 4)):
            frames = frames[None]  # one image, not a clip
        clip = [resize(_rgb(frame), size) for frame in frames[:MAX_VIDEO_FRAMES - kept]]
        clips.append(clip)
        kept += len(clip)
        if kept >= MAX_VIDEO_FRAMES:
            break
    if not clips:
        raise ValueError(f"background_dir={folder} holds no image or video ({', '.join(sorted(SUFFIXES))})")
    return clips


def _rgb(frame):
    frame = np.asarray(frame)
    if frame.ndim == 2:
        frame = np.repeat(frame[..., None], 3, axis=2)
    if frame.dtype != np.uint8:
        frame = np.clip(frame, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(frame[..., :3])
