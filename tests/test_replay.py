"""The replay buffer against a brute-force reading of the same episodes."""

import numpy as np
import pytest
import torch

from srl.data.replay import ReplayBuffer
from srl.errors import UserError

GAMMA = 0.9


def make_episodes(rng, count, open_last=True):
    """Random episodes; each observation is [episode id, t] so a sample tells where it came from."""
    episodes = []
    for index in range(count):
        length = int(rng.integers(1, 12))
        ending = "open" if open_last and index == count - 1 else rng.choice(["terminated", "truncated"])
        episodes.append({
            "id": index, "length": length, "ending": ending,
            "obs": [np.array([index, t], np.float32) for t in range(length + 1)],
            "action": [None] + [rng.uniform(-1, 1, 2).astype(np.float32) for _ in range(length)],
            "reward": [0.0] + [float(rng.normal()) for _ in range(length)],
        })
    return episodes


def fill(buffer, episodes):
    for episode in episodes:
        buffer.add_first(episode["obs"][0])
        for t in range(1, episode["length"] + 1):
            final = t == episode["length"]
            buffer.add(episode["action"][t], episode["reward"][t], episode["obs"][t],
                       terminated=final and episode["ending"] == "terminated",
                       truncated=final and episode["ending"] == "truncated")


def brute_force(episode, t, k, n, window):
    """What a sample starting at observation t of this episode must contain."""
    length = episode["length"]
    steps = min(n, length - t)
    stack = lambda u: np.concatenate([episode["obs"][max(u - back, 0)] for back in range(k - 1, -1, -1)])  # noqa
    ret = sum(GAMMA**i * episode["reward"][t + 1 + i] for i in range(steps))
    terminal = episode["ending"] == "terminated" and t + steps == length
    expected = {"obs": stack(t), "action": episode["action"][t + 1], "reward": ret,
                "discount": 0.0 if terminal else GAMMA**steps, "next_obs": stack(t + steps)}
    if window:
        inside = [t + j <= length for j in range(1, window + 1)]
        expected["window_mask"] = np.array(inside, np.float32)
        expected["window_obs"] = np.stack([stack(min(t + j, length)) for j in range(1, window + 1)])
        expected["window_action"] = np.stack([episode["action"][t + j] if ok else np.zeros(2, np.float32)
                                              for j, ok in zip(range(1, window + 1), inside)])
        expected["window_reward"] = np.array([episode["reward"][t + j] if ok else 0.0
                                              for j, ok in zip(range(1, window + 1), inside)], np.float32)
    return expected


def assert_batch_is_brute_force(batch, reading, keys=None):
    """Every sample of the batch against ``reading(episode_id, t)``, its brute-force reading, one comparison per
    field (a comparison per sample and field cost seconds); returns the samples' starts."""
    starts = [tuple(int(v) for v in obs[-2:]) for obs in batch.obs]
    expected = [reading(e, t) for e, t in starts]
    for key in keys or expected[0]:
        got = getattr(batch, key).numpy()
        want = np.stack([np.reshape(e[key], got.shape[1:]) for e in expected])
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6, err_msg=key)
    return starts


def valid_starts(episodes, n, lookahead, first_kept=None):
    starts = set()
    for episode in episodes:
        for t in range(episode["length"]):
            if episode["ending"] == "open" and t + lookahead > episode["length"]:
                continue
            if first_kept is not None and (episode["id"], t) not in first_kept:
                continue
            starts.add((episode["id"], t))
    return starts


@pytest.mark.parametrize("k,n,window", [(3, 3, 0), pytest.param(1, 1, 0, marks=pytest.mark.slow), (2, 5, 2),
                                        pytest.param(3, 3, 4, marks=pytest.mark.slow)])
def test_samples_match_brute_force_and_cover_every_valid_start(k, n, window):
    rng = np.random.default_rng(k * 100 + n * 10 + window)
    episodes = make_episodes(rng, 30)
    buffer = ReplayBuffer(10_000, (2,), torch.float32, 2, frame_stack=k, nstep=n, discount=GAMMA, seed=0)
    fill(buffer, episodes)
    seen = set()
    for _ in range(40):
        batch = buffer.sample(64, window=window)
        seen.update(assert_batch_is_brute_force(batch, lambda e, t: brute_force(episodes[e], t, k, n, window)))
    assert seen == valid_starts(episodes, n, max(n, window))


def test_window_obs_stacks_only_the_steps_asked_for():
    rng = np.random.default_rng(5)
    episodes = make_episodes(rng, 10)
    make = lambda: ReplayBuffer(10_000, (2,), torch.float32, 2, frame_stack=2, nstep=3, discount=GAMMA,  # noqa: E731
                                seed=0)
    full, partial = make(), make()
    fill(full, episodes)
    fill(partial, episodes)
    every, first = full.sample(32, window=3), partial.sample(32, window=3, window_obs=1)
    assert first.window_obs.shape == (32, 1, 4)
    assert torch.equal(first.window_obs[:, 0], every.window_obs[:, 0])
    assert torch.equal(first.window_action, every.window_action)


def test_short_return_at_episode_end_and_termination():
    buffer = ReplayBuffer(100, (2,), torch.float32, 2, frame_stack=1, nstep=3, discount=GAMMA, seed=0)
    episode = {"id": 0, "length": 2, "ending": "terminated", "obs": [np.array([0, t], np.float32) for t in range(3)],
               "action": [None, np.ones(2, np.float32), -np.ones(2, np.float32)], "reward": [0.0, 1.0, 2.0]}
    fill(buffer, [episode])
    batch = buffer.sample(200)
    for i in range(200):
        t = int(batch.obs[i, 1])
        if t == 0:  # two steps to the terminal: R = 1 + 0.9 * 2, no bootstrap
            assert batch.reward[i].item() == pytest.approx(1 + GAMMA * 2)
        else:
            assert batch.reward[i].item() == pytest.approx(2.0)
        assert batch.discount[i].item() == 0.0


def test_truncation_bootstraps_from_the_final_observation():
    buffer = ReplayBuffer(100, (2,), torch.float32, 2, frame_stack=1, nstep=3, discount=GAMMA, seed=0)
    episode = {"id": 0, "length": 1, "ending": "truncated", "obs": [np.array([0, t], np.float32) for t in range(2)],
               "action": [None, np.ones(2, np.float32)], "reward": [0.0, 5.0]}
    fill(buffer, [episode])
    batch = buffer.sample(4)
    assert torch.all(batch.discount == GAMMA) and torch.all(batch.reward == 5.0)
    assert torch.all(batch.next_obs[:, 1] == 1)


def test_frame_stack_repeats_the_first_frame_and_never_crosses_episodes():
    rng = np.random.default_rng(0)
    episodes = make_episodes(rng, 50)
    buffer = ReplayBuffer(10_000, (2,), torch.float32, 2, frame_stack=4, nstep=1, discount=GAMMA, seed=1)
    fill(buffer, episodes)
    batch = buffer.sample(2000)
    frames = batch.obs.reshape(2000, 4, 2)
    assert torch.all(frames[:, :, 0] == frames[:, -1:, 0]), "a stack mixes two episodes"
    t = frames[:, -1, 1]
    expected = torch.clamp(t[:, None] - torch.arange(3, -1, -1), min=0)
    assert torch.equal(frames[:, :, 1], expected)


def test_ring_eviction_never_serves_overwritten_frames():
    rng = np.random.default_rng(3)
    episodes = make_episodes(rng, 200)
    buffer = ReplayBuffer(64, (2,), torch.float32, 2, frame_stack=3, nstep=3, discount=GAMMA, seed=2)
    fill(buffer, episodes)
    total = sum(e["length"] + 1 for e in episodes)
    kept_entries = set()
    g = 0
    for episode in episodes:
        for t in range(episode["length"] + 1):
            if g >= total - 64:
                kept_entries.add((episode["id"], t))
            g += 1
    # A start is servable only if every frame its stack needs is still stored.
    servable = {(e, t) for (e, t) in kept_entries if all((e, max(t - b, 0)) in kept_entries for b in range(3))}
    seen = set()
    for _ in range(50):
        batch = buffer.sample(32)
        seen.update(assert_batch_is_brute_force(batch, lambda e, t: brute_force(episodes[e], t, 3, 3, 0),
                                                keys=("obs", "next_obs", "reward")))
    assert seen == valid_starts(episodes, 3, 3, first_kept=servable)


def test_pixel_frames_are_stored_once():
    buffer = ReplayBuffer(1000, (3, 84, 84), torch.uint8, 6, frame_stack=3, nstep=3, seed=0)
    frame_bytes = 3 * 84 * 84
    assert buffer.bytes_per_transition(episode_length=500) / frame_bytes < 1.05
    frames = [np.full((3, 84, 84), t, np.uint8) for t in range(11)]
    buffer.add_first(frames[0])
    for t in range(1, 11):
        buffer.add(np.zeros(6), 0.0, frames[t], terminated=False, truncated=t == 10)
    batch = buffer.sample(64)
    assert batch.obs.shape == (64, 9, 84, 84) and batch.obs.dtype == torch.uint8
    # Frame t is the constant t: each sample's stacks are those of its start t and of its n-step end.
    def stack(u):
        return torch.cat([torch.full((3, 84, 84), max(u - back, 0), dtype=torch.uint8) for back in (2, 1, 0)])

    starts = set()
    for i in range(64):
        t = int(batch.obs[i, -1, 0, 0])
        steps = min(3, 10 - t)
        starts.add(t)
        assert torch.equal(batch.obs[i], stack(t)) and torch.equal(batch.next_obs[i], stack(t + steps)), t
        assert batch.discount[i].item() == pytest.approx(0.99**steps)  # truncated: always a bootstrap
    assert starts <= set(range(10)) and len(starts) >= 8


def test_state_dict_round_trip_resumes_the_same_samples():
    rng = np.random.default_rng(5)
    episodes = make_episodes(rng, 20)
    a = ReplayBuffer(500, (2,), torch.float32, 2, frame_stack=3, nstep=3, discount=GAMMA, seed=7)
    fill(a, episodes[:15])
    a.sample(32)
    b = ReplayBuffer(500, (2,), torch.float32, 2, frame_stack=3, nstep=3, discount=GAMMA, seed=99)
    b.load_state_dict(a.state_dict())
    fill(a, episodes[15:])
    fill(b, episodes[15:])
    for x, y in zip(vars(a.sample(32, window=2)).values(), vars(b.sample(32, window=2)).values()):
        assert (x is None and y is None) or torch.equal(x, y)


def test_an_open_episode_is_closed_when_a_new_one_starts():
    buffer = ReplayBuffer(100, (2,), torch.float32, 2, frame_stack=1, nstep=3, discount=GAMMA, seed=0)
    buffer.add_first(np.array([0, 0], np.float32))
    buffer.add(np.zeros(2), 1.0, np.array([0, 1], np.float32), False, False)
    buffer.add_first(np.array([1, 0], np.float32))
    buffer.add(np.zeros(2), 1.0, np.array([1, 1], np.float32), False, True)
    batch = buffer.sample(50)
    assert torch.all(batch.obs[:, 0] == batch.next_obs[:, 0])  # no sample runs from episode 0 into 1


def test_proprioception_comes_back_at_the_start_and_the_nstep_end():
    rng = np.random.default_rng(11)
    episodes = make_episodes(rng, 20)
    buffer = ReplayBuffer(10_000, (2,), torch.float32, 2, frame_stack=3, nstep=3, discount=GAMMA, seed=0,
                          proprio_dim=3)
    for episode in episodes:  # proprio of observation t: [id, t, -t], unstacked
        hand = lambda t: np.array([episode["id"], t, -t], np.float32)  # noqa: E731
        buffer.add_first(episode["obs"][0], proprio=hand(0))
        for t in range(1, episode["length"] + 1):
            final = t == episode["length"]
            buffer.add(episode["action"][t], episode["reward"][t], episode["obs"][t],
                       terminated=final and episode["ending"] == "terminated",
                       truncated=final and episode["ending"] == "truncated", proprio=hand(t))
    batch = buffer.sample(256, window=2)
    for i in range(256):
        episode_id, t = (int(v) for v in batch.obs[i, -2:])
        steps = min(3, episodes[episode_id]["length"] - t)
        assert batch.proprio[i].tolist() == [episode_id, t, -t]
        assert batch.next_proprio[i].tolist() == [episode_id, t + steps, -(t + steps)]
    with pytest.raises(ValueError, match="pass proprio="):
        buffer.add_first(np.zeros(2, np.float32))
    with pytest.raises(ValueError, match="stores no proprioception"):
        ReplayBuffer(10, (2,), torch.float32, 2).add_first(np.zeros(2, np.float32), proprio=np.zeros(3, np.float32))
    # Checkpoints carry it; a buffer that expects it refuses a checkpoint without it.
    restored = ReplayBuffer(10_000, (2,), torch.float32, 2, frame_stack=3, nstep=3, discount=GAMMA, seed=5,
                            proprio_dim=3)
    restored.load_state_dict(buffer.state_dict())
    assert torch.equal(restored.proprio, buffer.proprio)
    plain = ReplayBuffer(10_000, (2,), torch.float32, 2, frame_stack=3, nstep=3, discount=GAMMA, seed=5)
    fill(plain, episodes[:3])
    with pytest.raises(UserError, match="proprioception changed"):
        restored.load_state_dict(plain.state_dict())


def fill_lanes(buffer, lanes):
    """Each lane's episodes, written interleaved step by step as N environments stepped together write them."""
    cursors = [(0, 0) for _ in lanes]  # (episode index, t) per lane
    while any(index < len(episodes) for (index, _), episodes in zip(cursors, lanes)):
        for lane, episodes in enumerate(lanes):
            index, t = cursors[lane]
            if index >= len(episodes):
                continue
            episode = episodes[index]
            if t == 0:
                buffer.add_first(episode["obs"][0], lane=lane)
            else:
                final = t == episode["length"]
                buffer.add(episode["action"][t], episode["reward"][t], episode["obs"][t],
                           terminated=final and episode["ending"] == "terminated",
                           truncated=final and episode["ending"] == "truncated", lane=lane)
            cursors[lane] = (index + 1, 0) if t == episode["length"] else (index, t + 1)


@pytest.mark.parametrize("sync_free", [False, pytest.param(True, marks=pytest.mark.slow)])  # sync-free vs rejection: below
def test_lanes_keep_each_environments_episodes_apart_and_cover_every_valid_start(sync_free):
    rng = np.random.default_rng(11)
    # Episode ids are unique over lanes: lane l holds ids 100 l, 100 l + 1, ...
    lanes = [[dict(e, id=100 * lane + e["id"], obs=[np.array([100 * lane + e["id"], t], np.float32)
                                                     for t in range(e["length"] + 1)])
              for e in make_episodes(rng, 12)] for lane in range(3)]
    by_id = {e["id"]: e for episodes in lanes for e in episodes}
    buffer = ReplayBuffer(9_000, (2,), torch.float32, 2, frame_stack=3, nstep=3, discount=GAMMA, seed=0,
                          num_lanes=3, sync_free=sync_free)
    fill_lanes(buffer, lanes)
    seen = set()
    for _ in range(60):
        batch = buffer.sample(64, window=2)
        seen.update(assert_batch_is_brute_force(batch, lambda e, t: brute_force(by_id[e], t, 3, 3, 2)))
    assert seen == valid_starts(list(by_id.values()), 3, 3)


def test_a_lane_ring_evicts_its_own_oldest_entries_only():
    rng = np.random.default_rng(4)
    lanes = [[dict(e, id=100 * lane + e["id"], obs=[np.array([100 * lane + e["id"], t], np.float32)
                                                     for t in range(e["length"] + 1)])
              for e in make_episodes(rng, 40, open_last=False)] for lane in range(2)]
    buffer = ReplayBuffer(120, (2,), torch.float32, 2, frame_stack=2, nstep=2, discount=GAMMA, seed=1, num_lanes=2)
    fill_lanes(buffer, lanes)
    kept = set()
    for lane, episodes in enumerate(lanes):  # the last 60 entries of each lane are what its ring holds
        entries = [(e["id"], t) for e in episodes for t in range(e["length"] + 1)]
        kept |= set(entries[-60:])
    for _ in range(30):
        batch = buffer.sample(32)
        for i in range(32):
            for frame in batch.obs[i].reshape(2, 2).tolist() + batch.next_obs[i].reshape(2, 2).tolist():
                assert (int(frame[0]), int(frame[1])) in kept


@pytest.mark.parametrize("lanes,window", [(1, 0), (1, 3), (3, 2)])
def test_the_sync_free_sampler_gives_the_rejection_samplers_batches(lanes, window):
    """The device path's one fixed draw keeps the first B valid candidates, which is what rejection returns
    whenever its first draw suffices: the same batches, field for field, from the same seed."""
    rng = np.random.default_rng(lanes * 10 + window)
    episodes = [make_episodes(rng, 15) for _ in range(lanes)]
    make = lambda sync_free: ReplayBuffer(10_000, (2,), torch.float32, 2, frame_stack=3, nstep=3,  # noqa: E731
                                          discount=GAMMA, seed=3, num_lanes=lanes, sync_free=sync_free)
    host, device = make(False), make(True)
    for buffer in (host, device):
        fill_lanes(buffer, episodes)
    for _ in range(20):
        a, b = host.sample(48, window=window), device.sample(48, window=window)
        for name in ("obs", "action", "reward", "discount", "next_obs", "window_obs", "window_action",
                     "window_reward", "window_mask"):
            if getattr(a, name) is not None or getattr(b, name) is not None:
                assert torch.equal(getattr(a, name), getattr(b, name)), name


def test_lanes_round_trip_through_a_checkpoint():
    rng = np.random.default_rng(8)
    episodes = [make_episodes(rng, 10) for _ in range(2)]
    make = lambda: ReplayBuffer(60, (2,), torch.float32, 2, frame_stack=2, nstep=2, discount=GAMMA,  # noqa: E731
                                seed=5, num_lanes=2)
    original = make()
    fill_lanes(original, episodes)
    restored = make()
    restored.load_state_dict(original.state_dict())
    for _ in range(5):
        a, b = original.sample(16), restored.sample(16)
        assert torch.equal(a.obs, b.obs) and torch.equal(a.reward, b.reward)
    with pytest.raises(UserError, match="number of environments"):
        ReplayBuffer(60, (2,), torch.float32, 2, frame_stack=2, nstep=2, seed=5).load_state_dict(original.state_dict())
