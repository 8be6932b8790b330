"""Every task of every suite works by name: the catalog matches the installed suites, each task composes with
its preset, and its environment resets and steps, giving observations of its declared space (from states:
rendering is tested per suite elsewhere)."""

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from srl.config import load_config
from srl.envs import _import_suite, catalog

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_the_catalog_is_every_task_of_the_installed_suites():
    from dm_control import suite
    import metaworld

    dmc = {f"{'cup' if domain == 'ball_in_cup' else domain}_{task}" for domain, task in suite.ALL_TASKS}
    assert set(catalog.DMC) == dmc | {"reach_duplo"}
    assert set(catalog.METAWORLD) == {name.removesuffix("-v3") for name in metaworld.ALL_V3_ENVIRONMENTS}
    assert set(catalog.ADROIT) == set(_import_suite("adroit").TASKS)
    assert len(set(catalog.DMC)) == len(catalog.DMC) and len(catalog.METAWORLD) == 50


def test_presets_reach_tasks_without_files():
    easy, medium = load_config(["task=dmc/walker_walk"]), load_config(["task=dmc/point_mass_easy"])
    assert (easy.num_train_frames, easy.batch_size) == (1_100_000, 512)  # its own file: easy, Table 3's batch
    assert (medium.num_train_frames, medium.stddev_schedule) == (3_100_000, "linear(1.0,0.1,500000)")
    paper, other = load_config(["task=metaworld/soccer", "agent=drm"]), load_config(["task=metaworld/reach", "agent=drm"])
    for cfg in (paper, other):  # one MetaWorld preset for the Table 4 tasks and the rest
        assert (cfg.discount, cfg.num_train_frames, cfg.drm.critic_head) == (0.97, 2_100_000, "dropout_layernorm")
    assert load_config(["task=adroit/door"]).drm.expectile == 0.6 and load_config(["task=adroit/pen"]).drm.expectile == 0.7


PIXELS_ONLY = {"reach_duplo"}  # dm_control.manipulation gives it no state observation


def tasks_that_do_not_step(suite, names, class_name):
    module = _import_suite(suite)
    failures = []
    for name in names:
        obs = "pixels" if name in PIXELS_ONLY else "states"
        cfg = load_config([f"task={suite}/{name}", f"obs={obs}"] + (["proprio=false"] if suite == "adroit" else []))
        assert cfg.task_name == f"{suite}/{name}"
        env = getattr(module, class_name)(name, 1, obs=obs, action_repeat=cfg.action_repeat)
        try:
            obs, _ = env.reset()
            action = np.zeros(env.action_space.shape, dtype=np.float32)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            space = env.observation_space
            if (obs.shape != space.shape or next_obs.shape != space.shape or next_obs.dtype != space.dtype
                    or not np.isfinite(next_obs).all() or np.ndim(reward) != 0 or not np.isfinite(reward)):
                failures.append(name)
        finally:
            env.close()
    return failures


def step_each(suite, names, class_name, processes=1):
    """Every task stepped; with ``processes`` > 1 the tasks are dealt to that many fresh processes, since
    building an environment is most of the cost (Meta-World's MT1 resets each task 50 times to draw its goals)
    and is the same in any process."""
    if processes == 1:
        failures = tasks_that_do_not_step(suite, names, class_name)
    else:
        hands = [names[i::processes] for i in range(processes)]
        with ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context("spawn")) as pool:
            found = pool.map(tasks_that_do_not_step, [suite] * processes, hands, [class_name] * processes)
            failures = [name for hand in found for name in hand]
    assert not failures, f"tasks that did not step: {failures}"


@pytest.mark.slow
def test_every_dmc_task_steps():
    step_each("dmc", catalog.DMC, "DMCEnv", processes=2)


@pytest.mark.slow
def test_every_metaworld_task_steps():
    step_each("metaworld", catalog.METAWORLD, "MetaWorldEnv", processes=2)


def test_every_adroit_task_steps():
    step_each("adroit", catalog.ADROIT, "AdroitEnv")
