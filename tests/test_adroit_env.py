"""Adroit through real gymnasium-robotics 1.4.2 and MuJoCo rendering (EGL, software on a CPU machine).

Rendering runs at about 20-70 frames/s here, so pixel tests use fast_render=True, msaa=False and few frames,
except where a test is about the defaults; everything about rewards, lengths and seeding uses states.
"""

import io

import mujoco
import numpy as np
import pytest
import torch

pytest.importorskip("gymnasium_robotics")

import gymnasium as gym  # noqa: E402

from srl.envs.adroit import (  # noqa: E402
    DRM_REWARD_SCALE, GOAL_ACHIEVED_STEPS, TASKS, AdroitEnv, drm_success, is_known,
)

STATE_DIMS = {"pen": 45, "hammer": 46, "door": 39, "relocate": 39}
ACTION_DIMS = {"pen": 24, "hammer": 26, "door": 28, "relocate": 30}
# Where the 24 hand joints sit in each task's state vector (pen, hammer, relocate: qpos[:-6]; door: qpos[1:-2]).
PROPRIO_IN_STATE = {"pen": 0, "hammer": 2, "door": 3, "relocate": 6}
HAND_JOINTS = ["WRJ1", "WRJ0", "FFJ3", "FFJ2", "FFJ1", "FFJ0", "MFJ3", "MFJ2", "MFJ1", "MFJ0", "RFJ3", "RFJ2",
               "RFJ1", "RFJ0", "LFJ4", "LFJ3", "LFJ2", "LFJ1", "LFJ0", "THJ4", "THJ3", "THJ2", "THJ1", "THJ0"]


@pytest.fixture
def make():
    envs = []

    def factory(*args, **kwargs):
        envs.append(AdroitEnv(*args, **kwargs))
        return envs[-1]

    yield factory
    for env in envs:  # an unclosed gymnasium renderer prints EGL tracebacks at exit
        env.close()


def fast(make, name, seed=0, **kwargs):
    return make(name, seed, fast_render=True, msaa=False, **kwargs)


def actions(env, n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (n, *env.action_space.shape)).astype(np.float32)


def force_door(env, hinge, hinge_velocity=0.0):
    """Put the door at ``hinge`` rad (1.35 or more is a success) with the hand at rest."""
    u = env._env
    u.data.qpos[u.door_hinge_addrs] = hinge
    u.data.qvel[:] = 0.0
    u.data.qvel[u.door_hinge_addrs] = hinge_velocity
    mujoco.mj_forward(u.model, u.data)


# --- spaces, observations, proprioception ---

def test_pixels_are_upright_uint8_frames_with_24d_proprioception(make):
    env = fast(make, "pen")
    obs, info = env.reset()
    assert obs.shape == (3, 84, 84) and obs.dtype == np.uint8 and obs.std() > 0
    assert env.observation_space.shape == (3, 84, 84) and env.observation_space.dtype == np.uint8
    assert np.array_equal(obs, env.render().transpose(2, 0, 1))
    # vil_camera looks at the table from above and in front: black sky in the top rows, the lit table in the
    # middle. Upside down, the sky would be at the bottom.
    rows = obs.mean(axis=(0, 2))
    assert rows[:10].max() < 5 and rows[40:60].mean() > 80 and rows[-10:].mean() > 5
    assert info["proprio"].shape == (24,) and info["proprio"].dtype == np.float32
    assert env.action_space.shape == (24,) and env.action_space.dtype == np.float32
    assert env.action_space.low.min() == -1 and env.action_space.high.max() == 1
    obs2, reward, terminated, truncated, info = env.step(np.zeros(24, np.float32))
    assert obs2.shape == (3, 84, 84) and obs2.dtype == np.uint8 and isinstance(reward, float)
    assert not terminated and not truncated
    assert set(info) >= {"success", "success_steps", "success_frames", "goal_held", "proprio"}
    assert np.array_equal(info["proprio"], env.proprioception()) and info["proprio"].dtype == np.float32


@pytest.mark.parametrize("name", TASKS)
def test_states_and_the_hand_joint_slice(make, name):
    env = make(name, 0, obs="states")
    state, info = env.reset()
    assert state.shape == (STATE_DIMS[name],) == env.observation_space.shape and state.dtype == np.float32
    assert env.action_space.shape == (ACTION_DIMS[name],)
    for action in actions(env, 3):
        state, _, _, _, info = env.step(action)
    assert state.dtype == np.float32
    proprio = info["proprio"]
    assert proprio.shape == (24,) and proprio.dtype == np.float32 and np.abs(proprio).max() > 0
    start = PROPRIO_IN_STATE[name]
    np.testing.assert_array_equal(proprio, state[start:start + 24])
    model = env._env.model
    qpos_names = {int(model.jnt_qposadr[j]): model.joint(j).name for j in range(model.njnt)}
    sl = env._proprio
    assert [qpos_names[i] for i in range(sl.start, sl.stop)] == HAND_JOINTS


def test_unknown_task_camera_and_reward_are_value_errors(make):
    assert is_known("hammer") and not is_known("hammer-v0") and TASKS == ("pen", "hammer", "door", "relocate")
    for kwargs in ({"name": "kitchen"}, {"camera": "top"}, {"reward": "shaped"}, {"obs": "rgb"}):
        with pytest.raises(ValueError):
            make(**{"name": "hammer", "seed": 0, "obs": "states", **kwargs})


# --- episode length ---

@pytest.mark.parametrize("name", TASKS)
def test_registered_horizon_is_a_truncation(make, name):
    registered = gym.spec(f"AdroitHand{name.capitalize()}-v1").max_episode_steps
    env = make(name, 0, obs="states", action_repeat=2)
    assert env.horizon == registered == 200  # gymnasium-robotics 1.4.2 registers 200 for all four
    env.reset()
    flags = [env.step(a)[2:4] for a in actions(env, 100)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    assert env._frames == 200


def test_action_repeat_stops_at_the_horizon_and_max_episode_frames_only_shortens(make):
    env = make("hammer", 0, obs="states", action_repeat=3)
    env.reset()
    flags = [env.step(a)[3] for a in actions(env, 67)]  # 66 steps of 3 frames, then 2
    assert flags[-1] and not any(flags[:-1]) and env._frames == 200
    env = make("pen", 0, obs="states", action_repeat=2, max_episode_frames=50)
    env.reset()
    flags = [env.step(a)[3] for a in actions(env, 25)]
    assert flags[-1] and not any(flags[:-1])
    env.reset()  # a reset starts the count again
    assert not env.step(actions(env, 1)[0])[3]
    env = make("pen", 0, obs="states", action_repeat=2, max_episode_frames=1000)
    env.reset()
    flags = [env.step(a)[3] for a in actions(env, 100)]
    assert flags[-1] and not any(flags[:-1])


# --- rewards ---

def corrected_hammer_reward(u):
    """The corrected formula by hand: mj_envs' hammer-v0 reward, written out from its definition."""
    d = u.data
    palm, hammer = d.site_xpos[u.S_grasp_site_id], d.xpos[u.obj_body_id]
    head, nail, goal = d.site_xpos[u.tool_site_id], d.site_xpos[u.target_obj_site_id], d.site_xpos[u.goal_site_id]
    dist = lambda a, b: float(np.sqrt(np.sum((a - b) ** 2)))  # noqa: E731
    reward = -0.1 * dist(palm, hammer) - dist(head, nail) - 10 * dist(nail, goal)
    reward -= 0.01 * float(np.sqrt(np.sum(d.qvel**2)))
    sunk = dist(nail, goal)
    reward += 2 * (hammer[2] > 0.04 and head[2] > 0.04) + 25 * (sunk < 0.02) + 75 * (sunk < 0.01)
    return reward, dist(palm, hammer)


def test_hammer_dense_reward_has_the_reach_sign_corrected(make):
    fixed = make("hammer", 3, obs="states", action_repeat=1)
    raw = make("hammer", 3, obs="states", action_repeat=1, reward="dense_raw")
    fixed.reset(), raw.reset()
    for i, action in enumerate(actions(fixed, 40)):
        if i == 30:  # drive the nail home in both, so the +25 and +75 bonuses are exercised too
            for env in (fixed, raw):
                env._env.data.qpos[26] = 0.1  # nail_dir, the nail's slide joint
                mujoco.mj_forward(env._env.model, env._env.data)
        r_fixed, r_raw = fixed.step(action)[1] / DRM_REWARD_SCALE["hammer"], raw.step(action)[1]
        by_hand, reach = corrected_hammer_reward(fixed._env)
        assert r_fixed == pytest.approx(by_hand, abs=1e-9)
        # 1.4.2 pays +0.1 * reach where mj_envs charges -0.1 * reach; nothing else differs.
        assert r_raw - r_fixed == pytest.approx(0.2 * reach, abs=1e-9) and reach > 0.05
    assert r_fixed > 90  # both nail bonuses
    # With action repeat the corrected reward is summed over the sub-steps.
    one, two = make("hammer", 3, obs="states", action_repeat=1), make("hammer", 3, obs="states", action_repeat=2)
    one.reset(), two.reset()
    for action in actions(one, 5):
        assert two.step(action)[1] == pytest.approx(one.step(action)[1] + one.step(action)[1], abs=1e-9)


def test_door_and_relocate_dense_rewards_differ_from_1_4_2_only_in_the_reach_sign(make):
    for name, reach in (("door", lambda u: u.data.site_xpos[u.grasp_site_id] - u.data.site_xpos[u.handle_site_id]),
                        ("relocate", lambda u: u.data.site_xpos[u.S_grasp_site_id] - u.data.xpos[u.obj_body_id])):
        fixed = make(name, 1, obs="states", action_repeat=1)
        raw = make(name, 1, obs="states", action_repeat=1, reward="dense_raw")
        fixed.reset(), raw.reset()
        for action in actions(fixed, 20):
            r_fixed, r_raw = fixed.step(action)[1] / DRM_REWARD_SCALE[name], raw.step(action)[1]
            assert r_raw - r_fixed == pytest.approx(0.2 * np.linalg.norm(reach(fixed._env)), abs=1e-9)
    pen = make("pen", 1, obs="states", action_repeat=1)
    pen_raw = make("pen", 1, obs="states", action_repeat=1, reward="dense_raw")
    pen.reset(), pen_raw.reset()
    for action in actions(pen, 5):
        # pen has no sign error; DrM's dense rewards are the mj_envs ones over 50 (pen), 100, 20, 30
        assert pen.step(action)[1] == pytest.approx(pen_raw.step(action)[1] / 50, abs=1e-12)


def test_sparse_reward_is_plus_10_or_minus_0_1_per_sub_step(make):
    env = make("door", 0, obs="states", action_repeat=2, reward="sparse")
    env.reset()
    rewards = [env.step(a)[1] for a in actions(env, 5, seed=1)]
    assert rewards == pytest.approx([-0.2] * 5)  # the door stays shut
    force_door(env, 1.5)
    reward, info = env.step(np.zeros(28, np.float32))[1::3]
    assert reward == pytest.approx(20.0) and info["success"]
    # Closing at about 1 rad/s from 1.365 rad, the door passes 1.35 rad during the three 10 ms sub-steps: some
    # succeed, some do not, and the reward is +10 for each that does and -0.1 for each other one.
    env = make("door", 0, obs="states", action_repeat=3, reward="sparse")
    env.reset()
    force_door(env, 1.365, hinge_velocity=-1.0)
    before = env._success_frames
    reward, info = env.step(np.zeros(28, np.float32))[1::3]
    k = info["success_frames"] - before
    assert 0 < k < 3 and reward == pytest.approx(10.0 * k - 0.1 * (3 - k))
    assert not info["success"]  # the flag is the last sub-step's


def test_success_counters_over_an_episode(make):
    env = make("door", 0, obs="states", action_repeat=2)
    env.reset()
    hinge = env._env.door_hinge_addrs
    steps = frames = 0
    for t, action in enumerate(actions(env, 100, seed=2) * 0.1):
        if t == 40:
            force_door(env, 1.5)  # open from here on; the door stays open with the hand still
        if t >= 40:
            action = np.zeros_like(action)
        _, _, terminated, truncated, info = env.step(action)
        assert info["success"] == (env._env.data.qpos[hinge] >= 1.35)
        steps += info["success"]
        frames = info["success_frames"]
        assert info["success_steps"] == steps
        assert info["goal_held"] == drm_success(frames, "door") == (frames > 25)
    assert truncated and not terminated
    assert steps == 60 and frames == 120 and info["goal_held"]
    env.reset()
    info = env.step(np.zeros(28, np.float32))[4]
    assert info["success_steps"] == info["success_frames"] == 0 and not info["goal_held"]
    assert GOAL_ACHIEVED_STEPS == {"pen": 20, "hammer": 25, "door": 25, "relocate": 25}
    assert not drm_success(20, "pen") and drm_success(21, "pen") and not drm_success(25, "hammer")


# --- seeding and resume ---

def run_episode(env, acts):
    obs, info = env.reset()
    out = [obs, info["proprio"]]
    for action in acts:
        obs, reward, _, _, info = env.step(action)
        out += [obs, np.float64(reward), np.float64(info["success"])]
    return out


def assert_same(a, b):
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


@pytest.mark.parametrize("name", ["hammer", "pen"])
def test_seeds_repeat_and_rng_state_replays_an_episode(make, name):
    env = make(name, 7, obs="states")
    acts = actions(env, 100)
    first = run_episode(env, acts)
    assert_same(first, run_episode(make(name, 7, obs="states"), acts))
    assert not np.array_equal(first[0], make(name, 8, obs="states").reset()[0])

    buffer = io.BytesIO()
    torch.save({"env": env.get_rng_state()}, buffer)  # checkpoints are loaded with weights_only=True
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)["env"]
    sample = env.action_space.sample()
    second = run_episode(env, acts)
    assert not np.array_equal(second[0], first[0])  # a new initial state (nail height / pen target)
    env.set_rng_state(state)
    assert_same(second, run_episode(env, acts))
    resumed = make(name, 123, obs="states")  # a resumed run builds its env from its seed, then loads the state
    resumed.set_rng_state(state)
    assert_same(second, run_episode(resumed, acts))
    assert np.array_equal(resumed.action_space.sample(), sample)


def test_rng_state_replays_pixel_episodes(make):
    env = fast(make, "hammer", seed=5)
    acts = actions(env, 3)
    state = env.get_rng_state()
    first = run_episode(env, acts)
    env.set_rng_state(state)
    assert_same(first, run_episode(env, acts))


# --- rendering ---

def frames_of(env, acts):
    obs, _ = env.reset()
    out = [obs]
    for action in acts:
        out.append(env.step(action)[0])
    return out


@pytest.mark.slow
def test_two_envs_render_alternately_as_each_does_alone(make):
    # Different render settings give the two GL contexts different buffers, so a frame drawn into the other
    # env's context would differ (by about 70/255 on average, measured) and not only where the scenes do.
    settings = {"pen": dict(fast_render=True, msaa=False), "hammer": dict(fast_render=True, msaa=True, image_size=64)}
    alone = {}
    for name, kwargs in settings.items():
        env = make(name, 0, **kwargs)
        alone[name] = frames_of(env, actions(env, 3))
        env.close()
    pen, hammer = (make(name, 0, **kwargs) for name, kwargs in settings.items())
    together = {"pen": [pen.reset()[0]], "hammer": [hammer.reset()[0]]}
    for a_pen, a_hammer in zip(actions(pen, 3), actions(hammer, 3)):
        together["pen"].append(pen.step(a_pen)[0])
        together["hammer"].append(hammer.step(a_hammer)[0])
    for name in settings:
        assert_same(alone[name], together[name])


@pytest.mark.slow
def test_render_size_renders_natively_and_is_bounded_by_the_buffer(make):
    small, large = fast(make, "door", seed=2), fast(make, "door", seed=2, image_size=256)
    small.reset(), large.reset()
    frame = small.render(256)
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8
    assert np.array_equal(frame, large.render())  # the same view at 256, not an upscaled 84 frame
    assert small.render().shape == (84, 84, 3)
    with pytest.raises(ValueError):
        small.render(300)  # fast_render shrinks the offscreen buffer to max(image_size, 256)


@pytest.mark.slow
def test_fast_render_is_close_to_the_default(make):
    default = make("hammer", 4)  # shadow map 4096, 8x MSAA: the default quality, about 20-35 frames/s here
    quick = fast(make, "hammer", seed=4)
    obs_default, _ = default.reset()
    obs_quick, _ = quick.reset()
    assert obs_default.shape == (3, 84, 84) and obs_default.dtype == np.uint8
    diff = np.abs(obs_default.astype(int) - obs_quick.astype(int))
    assert 0 < diff.mean() < 6  # about 2/255 measured: edges (no MSAA) and blurrier shadows
    assert default.render(512).shape == (512, 512, 3)  # the default buffer is 3024x1680
