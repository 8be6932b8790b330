"""An environment in its own process behaves as the same environment in this one."""

import os
import signal
import socket
import subprocess
import sys
from multiprocessing.connection import Connection

import numpy as np
import pytest

from srl.envs.dmc import DMCEnv
from srl.envs.process import ProcessEnv
from srl.errors import UserError

KWARGS = dict(name="cartpole_balance", seed=3, fast_render=True, msaa=False)


@pytest.mark.slow
def test_a_remote_env_matches_the_local_one_step_for_step_and_after_an_rng_restore():
    remote, local = ProcessEnv("srl.envs.dmc", "DMCEnv", **KWARGS), DMCEnv(**KWARGS)
    try:
        assert remote.observation_space == local.observation_space and remote.action_space == local.action_space
        rng = np.random.default_rng(0)
        for episode in range(2):
            if episode == 1:
                state = local.get_rng_state()
                remote.set_rng_state(remote.get_rng_state())  # the round trip through the pipe keeps it usable
                local.set_rng_state(state)
            assert np.array_equal(remote.reset()[0], local.reset()[0])
            for _ in range(5):
                action = rng.uniform(-1, 1, 1).astype(np.float32)
                (a, r, te, tr, _), (b, s, te2, tr2, _) = remote.step(action), local.step(action)
                assert np.array_equal(a, b) and r == s and (te, tr) == (te2, tr2)
        assert np.array_equal(remote.render(64), local.render(64))
    finally:
        remote.close()
        local.close()


@pytest.mark.slow
def test_errors_come_back_as_themselves_and_the_env_keeps_working():
    remote = ProcessEnv("srl.envs.dmc", "DMCEnv", **KWARGS)
    try:
        remote.reset()
        with pytest.raises(ValueError, match="broadcast"):
            remote.step(np.zeros(5, np.float32))
        assert remote.step(np.zeros(1, np.float32))[0].shape == (3, 84, 84)
    finally:
        remote.close()
    remote.close()  # twice is fine
    with pytest.raises(RuntimeError, match="closed"):
        remote.reset()


@pytest.mark.slow
def test_a_failing_constructor_is_reported_in_the_parent():
    with pytest.raises(AttributeError):
        ProcessEnv("srl.envs.dmc", "NoSuchEnv", **KWARGS)


@pytest.mark.slow
def test_a_dead_child_is_one_sentence():
    remote = ProcessEnv("srl.envs.dmc", "DMCEnv", **KWARGS)
    os.kill(remote._process.pid, signal.SIGKILL)
    with pytest.raises(UserError, match=r"died \(exit code -9\).*relaunch") as info:
        remote.reset()
    assert "\n" not in str(info.value)
    remote.close()


def _episode(env, actions):
    frames = [env.reset()[0]]
    frames += [env.step(action)[0] for action in actions]
    return frames


@pytest.mark.slow
def test_train_and_eval_envs_of_two_suites_rendering_alternately_match_each_alone():
    """The pitfall of docs/suites.md (Rendering): gymnasium-MuJoCo envs in one process draw into each other's contexts."""
    from srl.config import load_config
    from srl.envs import make_env

    pen = load_config(["task=adroit/pen", "fast_render=true", "msaa=false"])
    hammer = load_config(["task=adroit/hammer"])  # other render settings: a wrong context shows
    pick_place = load_config(["task=metaworld/pick-place", "fast_render=true", "msaa=false"])
    dmc = load_config(["task=dmc/cartpole_balance", "fast_render=true", "msaa=false"])
    specs = [(pen, 1, False), (pen, 2, True), (hammer, 1, False), (pick_place, 1, False), (pick_place, 2, True),
             (dmc, 1, False)]
    rng = np.random.default_rng(0)
    envs = [make_env(cfg, seed, evaluation=evaluation) for cfg, seed, evaluation in specs]
    try:
        actions = [[rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(4)] for env in envs]
        together = [[env.reset()[0]] for env in envs]
        for step in range(4):  # interleaved: every env renders between two renders of any other
            for index, env in enumerate(envs):
                together[index].append(env.step(actions[index][step])[0])
    finally:
        for env in envs:
            env.close()
    for (cfg, seed, evaluation), acts, frames in zip(specs, actions, together):
        alone = make_env(cfg, seed, evaluation=evaluation)
        try:
            for a, b in zip(_episode(alone, acts), frames):
                assert np.array_equal(a, b), f"{cfg.task_name} seed {seed}: pixels differ from the env alone"
        finally:
            alone.close()


@pytest.mark.slow
def test_a_parent_that_asks_close_and_leaves_gets_no_traceback_from_its_child():
    # A process that exits right after closing its envs (a benchmark stage at the end of its box) must not
    # leave a BrokenPipeError traceback from each child in its log.
    mine, theirs = socket.socketpair()
    child = subprocess.Popen([sys.executable, "-c", f"from srl.envs.process import serve; serve({theirs.fileno()})"],
                             pass_fds=(theirs.fileno(),), stderr=subprocess.PIPE, text=True)
    theirs.close()
    conn = Connection(mine.detach())
    conn.send(("srl.envs.dmc", "DMCEnv", KWARGS))
    assert conn.recv()[0]
    conn.send(("close", (), {}))
    conn.close()  # before the child can answer
    _, stderr = child.communicate(timeout=60)
    assert child.returncode == 0 and "Traceback" not in stderr, stderr
