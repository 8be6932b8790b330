"""Meta-World v3 through real MetaWorld and MuJoCo rendering (EGL, software on a CPU machine).

Rendering at default quality runs at a few frames per second here, so tests render with
``fast_render=True, msaa=False`` unless they are about the default, and use state observations when they
are about episodes or rewards.
"""

import io
import warnings

import numpy as np
import pytest
import torch
from PIL import Image

pytest.importorskip("metaworld")

from srl.envs.metaworld import TASKS, MetaWorldEnv, is_known  # noqa: E402  (chooses the GL backend first)
from srl.config import load_config  # noqa: E402
from srl.errors import UserError  # noqa: E402

import mujoco  # noqa: E402, I001

FAST = dict(fast_render=True, msaa=False)


def expert(name):
    from metaworld.policies import ENV_POLICY_MAP

    policy = ENV_POLICY_MAP[f"{name}-v3"]()

    def act(obs):
        with warnings.catch_warnings():  # "Constant(s) may be too high": the experts overshoot [-1, 1]
            warnings.simplefilter("ignore", UserWarning)
            return np.clip(policy.get_action(obs), -1.0, 1.0).astype(np.float32)
    return act


def raw_render(env):
    """MuJoCo's frame before the wrapper flips it."""
    viewer = env._renderer._get_viewer("rgb_array")
    viewer.make_context_current()
    return viewer.render("rgb_array", camera_id=env._camera_id)


def run(env, actions):
    return [env.step(a) for a in actions]


def test_names_tasks_and_unknown_names():
    assert TASKS == ("pick-place", "coffee-push", "stick-pull", "box-close", "coffee-pull", "soccer")
    assert all(is_known(name) for name in TASKS)
    assert is_known("door-open") and is_known("pick_place") and not is_known("pick-plac")
    with pytest.raises(ValueError, match="ALL_V3_ENVIRONMENTS"):
        MetaWorldEnv("pick-plac", seed=0)


def test_unknown_camera_raises_instead_of_using_the_free_camera():
    with pytest.raises(ValueError, match="corner4"):
        MetaWorldEnv("reach", seed=0, camera="front")


@pytest.mark.slow
def test_pixels_are_single_uint8_frames_and_actions_lie_in_the_unit_box():
    env = MetaWorldEnv("pick-place", seed=0, **FAST)
    obs, info = env.reset()
    assert obs.shape == (3, 84, 84) == env.observation_space.shape and obs.dtype == np.uint8 and obs.std() > 0
    assert info == {}
    assert env.action_space.shape == (4,) and env.action_space.dtype == np.float32
    assert env.action_space.low.min() == -1 and env.action_space.high.max() == 1
    obs2, reward, terminated, truncated, info = env.step(np.ones(4, np.float32))
    assert obs2.shape == (3, 84, 84) and obs2.dtype == np.uint8 and not np.array_equal(obs, obs2)
    assert 0.0 <= reward <= 20.0 and not terminated and not truncated
    assert info == {"success": 0.0}
    assert np.array_equal(obs2, env.render().transpose(2, 0, 1))
    env.close()


def test_states_are_39_float32_values():
    env = MetaWorldEnv("pick-place", seed=0, obs="states")
    obs, _ = env.reset()
    assert obs.shape == (39,) == env.observation_space.shape and obs.dtype == np.float32
    obs, *_ = env.step(env.action_space.sample())
    assert obs.shape == (39,) and obs.dtype == np.float32
    env.close()


def _image_row(env, point):
    """Row of ``point`` (world) in MuJoCo's own image of the env's camera (row 0 at the top)."""
    model, data = env._env.unwrapped.model, env._env.unwrapped.data
    axes = data.cam_xmat[env._camera_id].reshape(3, 3)
    local = axes.T @ (point - data.cam_xpos[env._camera_id])
    focal = 0.5 * env._size / np.tan(np.deg2rad(model.cam_fovy[env._camera_id]) / 2)
    return 0.5 * env._size - focal * local[1] / -local[2]


@pytest.mark.slow
@pytest.mark.parametrize("camera,flipped", [("corner2", True), ("corner4", True), ("gripperPOV", False)])
def test_frames_are_upright(camera, flipped):
    env = MetaWorldEnv("pick-place", seed=0, camera=camera, **FAST)
    obs, _ = env.reset()
    raw = raw_render(env)
    assert np.array_equal(obs.transpose(1, 2, 0), raw[::-1] if flipped else raw)
    # The hand and a point 20 cm above it: in MuJoCo's image the upper point is lower down for the corner
    # cameras; after the flip, up is up for every camera.
    hand = env._env.unwrapped.tcp_center
    low, high = _image_row(env, hand), _image_row(env, hand + [0.0, 0.0, 0.2])
    assert (high > low) == flipped
    if flipped:
        low, high = env._size - 1 - low, env._size - 1 - high
    assert high < low
    env.close()


def test_corner4_is_the_close_up_of_corner2():
    env = MetaWorldEnv("pick-place", seed=0, obs="states", camera="corner4")
    model = env._env.unwrapped.model
    corner2 = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "corner2")
    assert np.allclose(model.cam_pos[env._camera_id], [0.75, 0.075, 0.7])  # DrM's corner2 position
    assert np.allclose(model.cam_quat[env._camera_id], model.cam_quat[corner2])
    env.close()


@pytest.mark.slow
def test_episodes_are_500_frames_truncated_and_never_terminated():
    env = MetaWorldEnv("reach", seed=0, obs="states", action_repeat=2)
    for _ in range(2):  # the second episode checks that reset restarts the count
        env.reset()
        flags = [step[2:4] for step in run(env, [env.action_space.sample() for _ in range(250)])]
        assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    env.close()


@pytest.mark.slow
def test_action_repeat_stops_at_the_end_of_the_episode():
    env = MetaWorldEnv("reach", seed=0, obs="states", action_repeat=3)
    env.reset()
    flags = [step[3] for step in run(env, [np.zeros(4, np.float32)] * 167)]
    assert flags == [False] * 166 + [True]  # 166 x 3 + 2 = 500 frames
    assert env._env.unwrapped.curr_path_length == 500
    env.close()


def test_max_episode_frames_shortens_episodes():
    env = MetaWorldEnv("reach", seed=0, obs="states", action_repeat=2, max_episode_frames=20)
    env.reset()
    assert [step[3] for step in run(env, [np.zeros(4, np.float32)] * 10)] == [False] * 9 + [True]
    env.reset()
    assert env._env.unwrapped.curr_path_length == 0
    env.close()


@pytest.mark.slow
def test_sparse_reward_is_the_success_flag():
    # The scripted expert solves pick-place (seed 0, MT1's first draw) at its 59th step (t=58 from 0).
    env = MetaWorldEnv("pick-place", seed=0, obs="states", action_repeat=1, reward="sparse", goals="mt1")
    act = expert("pick-place")
    obs, _ = env.reset()
    rewards, successes = [], []
    for _ in range(100):
        obs, reward, _, _, info = env.step(act(obs))
        rewards.append(reward), successes.append(info["success"])
    assert rewards == successes
    assert set(rewards) == {0.0, 1.0} and rewards.index(1.0) == 58
    env.close()


@pytest.mark.slow
def test_action_repeat_sums_rewards_and_reports_success_at_any_sub_step():
    # Seed 1's expert first succeeds on the second sub-step of agent step 25, so that step is a mixed one.
    one = MetaWorldEnv("pick-place", seed=1, obs="states", action_repeat=1)
    two = MetaWorldEnv("pick-place", seed=1, obs="states", action_repeat=2)
    sparse = MetaWorldEnv("pick-place", seed=1, obs="states", action_repeat=2, reward="sparse")
    act = expert("pick-place")
    obs_one, _ = one.reset()
    obs, _ = two.reset()
    sparse.reset()
    assert np.array_equal(obs, obs_one)  # the same seed draws the same task
    mixed = 0
    for _ in range(40):
        action = act(obs)
        subs = run(one, [action, action])
        obs, reward, _, _, info = two.step(action)
        sparse_reward = sparse.step(action)[1]
        sub_success = [sub[4]["success"] for sub in subs]
        assert np.array_equal(obs, subs[1][0])
        assert reward == pytest.approx(subs[0][1] + subs[1][1]) and 0.0 <= reward <= 20.0
        assert info["success"] == max(sub_success) and sparse_reward == sum(sub_success)
        mixed += sub_success[0] != sub_success[1]
    assert mixed >= 1
    for env in (one, two, sparse):
        env.close()


@pytest.mark.slow
def test_dense_rewards_lie_in_0_to_10_per_frame():
    env = MetaWorldEnv("pick-place", seed=0, obs="states", action_repeat=2)
    act = expert("pick-place")
    obs, _ = env.reset()
    rewards = []
    for _ in range(250):
        obs, reward, *_ = env.step(act(obs))
        rewards.append(reward)
    assert min(rewards) >= 0.0 and max(rewards) <= 20.0 and max(rewards) > 19.0  # the expert earns ~10/frame
    env.close()


def _episode(env, seed, steps=25):
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 4)).astype(np.float32)
    obs, _ = env.reset()
    return [obs] + [step[0] for step in run(env, actions)]


@pytest.mark.slow
@pytest.mark.parametrize("goals", ["fresh", "mt1"])
def test_seeds_repeat_and_each_reset_draws_a_task(goals):
    a = MetaWorldEnv("pick-place", seed=3, obs="states", max_episode_frames=50, goals=goals)
    b = MetaWorldEnv("pick-place", seed=3, obs="states", max_episode_frames=50, goals=goals)
    c = MetaWorldEnv("pick-place", seed=4, obs="states", max_episode_frames=50, goals=goals)
    episodes_a = [_episode(a, k) for k in range(4)]
    episodes_b = [_episode(b, k) for k in range(4)]
    assert all(np.array_equal(x, y) for ea, eb in zip(episodes_a, episodes_b) for x, y in zip(ea, eb))
    assert not np.array_equal(_episode(c, 0)[0], episodes_a[0][0])
    # Each reset draws new positions (fresh) or picks one of MT1's 50 configurations (mt1).
    assert len({tuple(episode[0][36:39]) for episode in episodes_a}) > 1
    assert len({tuple(episode[0][4:7]) for episode in episodes_a}) > 1
    # reset(seed=...) reseeds the choice among the (seed-fixed) 50 configurations.
    a.reset(), a.reset()
    assert np.array_equal(a.reset(seed=7)[0], b.reset(seed=7)[0])
    for env in (a, b, c):
        env.close()


def _goals(env, resets):
    return [tuple(np.round(env.reset()[0][36:39], 6)) for _ in range(resets)]


@pytest.mark.slow
def test_fresh_goals_are_new_on_every_reset_where_mt1_draws_from_its_pool_of_50():
    """DrM's protocol (_freeze_rand_vec = False): 200 resets give 200 goals, none from MT1's pool; MT1's give
    at most 50. The default is DrM's, for every MetaWorld task."""
    fresh = MetaWorldEnv("pick-place", seed=2, obs="states", max_episode_frames=10)
    mt1 = MetaWorldEnv("pick-place", seed=2, obs="states", max_episode_frames=10, goals="mt1")
    fresh_goals, pool = _goals(fresh, 200), set(_goals(mt1, 300))
    assert len(set(fresh_goals)) == 200 and len(pool) <= 50
    assert not set(fresh_goals) & pool
    # Drawn from the task's random-reset space: the goal stays inside the bounds MetaWorld samples from.
    space = fresh._env.unwrapped._random_reset_space
    assert fresh._env.unwrapped._last_rand_vec.shape == space.low.shape
    assert np.all(fresh._env.unwrapped._last_rand_vec >= space.low) and np.all(fresh._env.unwrapped._last_rand_vec
                                                                             <= space.high)
    assert load_config(["task=metaworld/soccer"]).metaworld_goals == "fresh"
    with pytest.raises(UserError, match="metaworld_goals=mt1 applies to the metaworld suite only"):
        load_config(["task=dmc/walker_walk", "metaworld_goals=mt1"])
    fresh.close(), mt1.close()


@pytest.mark.slow
@pytest.mark.parametrize("goals", ["fresh", "mt1"])
def test_rng_state_replays_the_next_episode_through_a_checkpoint(goals):
    env = MetaWorldEnv("pick-place", seed=5, obs="states", max_episode_frames=50, goals=goals)
    _episode(env, 0)
    buffer = io.BytesIO()
    torch.save({"env": env.get_rng_state()}, buffer)  # as the trainer's checkpoint stores it
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)["env"]
    assert state == env.get_rng_state()
    expected = [_episode(env, 1), _episode(env, 2)]
    env.set_rng_state(state)
    assert all(np.array_equal(x, y) for x, y in zip(_episode(env, 1), expected[0]))
    # A fresh env of the same seed (whose generators have moved on) resumes at the same point too.
    fresh = MetaWorldEnv("pick-place", seed=5, obs="states", max_episode_frames=50, goals=goals)
    _episode(fresh, 7), _episode(fresh, 8), _episode(fresh, 9)
    fresh.set_rng_state(state)
    replay = [_episode(fresh, 1), _episode(fresh, 2)]
    assert all(np.array_equal(x, y) for e, r in zip(expected, replay) for x, y in zip(e, r))
    env.close(), fresh.close()


@pytest.mark.slow
def test_two_envs_rendering_alternately_give_their_own_pixels():
    def frames_alone(name, seed):
        env = MetaWorldEnv(name, seed=seed, action_repeat=1, max_episode_frames=4, **FAST)
        frames = _episode(env, seed, steps=3)
        env.close()
        return frames

    alone = {"pick-place": frames_alone("pick-place", 0), "soccer": frames_alone("soccer", 1)}
    first = MetaWorldEnv("pick-place", seed=0, action_repeat=1, max_episode_frames=4, **FAST)
    # Made last, the second env's GL context is the current one when the first renders.
    second = MetaWorldEnv("soccer", seed=1, action_repeat=1, max_episode_frames=4, **FAST)
    together = {"pick-place": [first.reset()[0]], "soccer": [second.reset()[0]]}
    for k in range(3):
        for env, name, seed in ((first, "pick-place", 0), (second, "soccer", 1)):
            action = np.random.default_rng(seed).uniform(-1, 1, (3, 4)).astype(np.float32)[k]
            together[name].append(env.step(action)[0])
    for name in alone:
        assert all(np.array_equal(x, y) for x, y in zip(alone[name], together[name])), name
    first.close(), second.close()


@pytest.mark.slow
def test_fast_render_is_close_to_the_default_and_videos_render_at_their_own_size():
    default = MetaWorldEnv("pick-place", seed=0)
    fast = MetaWorldEnv("pick-place", seed=0, fast_render=True)
    fastest = MetaWorldEnv("pick-place", seed=0, **FAST)
    frames = [env.reset()[0].astype(np.float64) for env in (default, fast, fastest)]
    assert 0 < np.abs(frames[1] - frames[0]).mean() < 1.0  # measured 0.2 (smaller shadow map)
    assert np.abs(frames[2] - frames[0]).mean() < 6.0  # measured 3.1 (no multisampling: edges)
    vis = fast._env.unwrapped.model.vis
    assert (vis.quality.shadowsize, vis.global_.offwidth, vis.quality.offsamples) == (256, 84, 4)
    assert default._env.unwrapped.model.vis.quality.shadowsize == 4096

    # A 256-pixel video frame, oriented as the observation: its 84-pixel block means match it far
    # better than those of the frame flipped the other way round.
    big = fastest.render(256)
    assert big.shape == (256, 256, 3) and big.dtype == np.uint8
    small = np.asarray(Image.fromarray(big).resize((84, 84), Image.BILINEAR), np.float64).transpose(2, 0, 1)
    same = np.abs(small - frames[2]).mean()
    assert same < 0.5 * np.abs(small[:, ::-1] - frames[2]).mean()
    # The observations are unaffected by the video viewer.
    assert np.array_equal(fastest.render().transpose(2, 0, 1), frames[2].astype(np.uint8))
    for env in (default, fast, fastest):
        env.close()
