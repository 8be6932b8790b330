"""Distracting backgrounds on dm_control pixels: real renders, real segmentation, real image files."""

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest

from srl.config import load_config
from srl.envs import make_env
from srl.envs.dmc import DMCEnv
from srl.errors import UserError


def behind_the_scene(env):
    """Pixels showing the skybox or a plane geom, from the test's own segmentation render."""
    physics = env._env.physics
    size = env.observation_space.shape[-1]
    ids, types = np.moveaxis(physics.render(size, size, camera_id=env._camera_id, segmentation=True), -1, 0)
    planes = np.flatnonzero(physics.model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    return (ids == -1) | ((types == mujoco.mjtObj.mjOBJ_GEOM) & np.isin(ids, planes))


def frames(env, steps=3):
    out = [env.reset()[0]]
    action = np.zeros(env.action_space.shape, np.float32)
    out += [env.step(action)[0] for _ in range(steps)]
    return np.array(out)


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.slow) if name != "cartpole_swingup" else name
                                  for name in ("walker_walk", "cheetah_run", "cartpole_swingup", "reacher_easy",
                                               "finger_spin")])
def test_the_background_replaces_exactly_the_floor_and_the_sky(name):
    plain, noisy = DMCEnv(name, seed=0), DMCEnv(name, seed=0, background="noise")
    a, b = frames(plain, 2)[-1], frames(noisy, 2)[-1]  # the two envs share their states step by step
    mask = behind_the_scene(plain)
    assert 0.1 < mask.mean() < 0.99
    assert np.array_equal(a[:, ~mask], b[:, ~mask])  # the agent's pixels are the plain render's
    changed = np.any(a[:, mask] != b[:, mask], axis=0)
    assert changed.mean() > 0.95  # uniform noise matches a plain pixel in all channels rarely


def test_fast_render_composites_the_same_way():
    plain, shapes = DMCEnv("walker_walk", 0, fast_render=True), DMCEnv("walker_walk", 0, fast_render=True,
                                                                        background="shapes")
    a, b = plain.reset()[0], shapes.reset()[0]
    mask = behind_the_scene(plain)
    assert np.array_equal(a[:, ~mask], b[:, ~mask]) and not np.array_equal(a[:, mask], b[:, mask])


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["shapes", "noise"])
def test_a_seed_repeats_its_backgrounds_another_differs_and_they_move(kind):
    first = frames(DMCEnv("cartpole_swingup", seed=3, background=kind))
    assert np.array_equal(first, frames(DMCEnv("cartpole_swingup", seed=3, background=kind)))
    assert not np.array_equal(first, frames(DMCEnv("cartpole_swingup", seed=4, background=kind)))
    assert not np.array_equal(first[0], first[-1])


@pytest.mark.slow
def test_a_saved_state_replays_the_next_episodes_backgrounds():
    env = DMCEnv("cartpole_swingup", seed=5, background="shapes")
    env.reset()
    state = env.get_rng_state()
    after = frames(env, 1)
    resumed = DMCEnv("cartpole_swingup", seed=8, background="shapes")
    resumed.set_rng_state(state)
    assert np.array_equal(frames(resumed, 1), after) and set(state) == {"task", "background"}


@pytest.mark.slow
def test_default_pixels_are_unchanged():
    cfg = load_config(["task=dmc/cartpole_swingup"])
    assert np.array_equal(frames(make_env(cfg, 2)), frames(DMCEnv("cartpole_swingup", 2)))


@pytest.mark.slow
def test_the_eval_env_draws_other_backgrounds_and_eval_background_changes_their_kind():
    cfg = load_config(["task=dmc/cartpole_swingup", "background=shapes"])
    train, evaluation = make_env(cfg, 1), make_env(cfg, 1, evaluation=True)
    assert np.array_equal(frames(train), frames(evaluation))  # the same seed: the same draw
    other = make_env(cfg, 10_001, evaluation=True)
    assert not np.array_equal(frames(train)[0], frames(other)[0])
    noise = make_env(load_config(["task=dmc/cartpole_swingup", "background=shapes", "eval_background=noise"]), 1,
                     evaluation=True)
    shown = frames(noise)
    mask = behind_the_scene(noise)
    assert not np.array_equal(frames(train)[-1][:, mask], shown[-1][:, mask])
    assert shown[-1][:, mask].std() > 60  # uniform noise: std 74; the shapes are flat colours


def test_background_dir_reads_a_folder_of_pngs(tmp_path):
    colours = [(250, 10, 10), (10, 250, 10), (10, 10, 250)]
    for index, colour in enumerate(colours):
        iio.imwrite(tmp_path / f"{index}.png", np.broadcast_to(np.uint8(colour), (40, 60, 3)))
    (tmp_path / "notes.txt").write_text("not an image")
    cfg = load_config(["task=dmc/cartpole_swingup", "background=video", f"background_dir={tmp_path}"])
    env = make_env(cfg, 0)
    seen = set()
    for _ in range(8):
        obs = env.reset()[0]
        mask = behind_the_scene(env)
        pixels = obs[:, mask]
        assert (pixels == pixels[:, :1]).all()  # one image a whole episode, filling the background
        seen.add(tuple(pixels[:, 0]))
    assert len(seen) > 1 and seen <= set(colours)


@pytest.mark.slow
def test_bad_background_settings_are_one_sentence(tmp_path):
    (tmp_path / "empty").mkdir()
    cases = [(["background=video"], "not a folder"),
             (["background=video", f"background_dir={tmp_path / 'missing'}"], "not a folder"),
             ([f"background_dir={tmp_path}"], "background=video"),
             (["obs=states", "background=shapes"], "dmc pixels only"),
             (["background=sky"], "background")]
    for overrides, words in cases:
        with pytest.raises(UserError) as info:
            load_config(["task=dmc/walker_walk", *overrides])
        assert words in str(info.value) and "\n" not in str(info.value)
    cfg = load_config(["task=dmc/walker_walk", "background=video", f"background_dir={tmp_path / 'empty'}"])
    with pytest.raises(UserError, match="holds no image or video"):
        make_env(cfg, 0)
    with pytest.raises(UserError, match="does not render"):
        make_env(load_config(["task=dmc/reach_duplo", "background=noise"]), 0)
