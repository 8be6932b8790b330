import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

import pytest  # noqa: E402

# A pixel run small enough for a test: 50-step episodes of cartpole, 64-pixel frames, tiny networks and batches.
TINY = ["task=dmc/cartpole_balance", "max_episode_frames=100", "num_seed_frames=100", "num_train_frames=600",
        "batch_size=8", "hidden_dim=32", "feature_dim=16", "replay_buffer_size=2000", "eval_every_frames=200",
        "num_eval_episodes=1", "checkpoint_every_frames=200", "fast_render=true", "msaa=false", "image_size=64"]


@pytest.fixture
def tiny(tmp_path):
    return TINY + [f"runs_dir={tmp_path / 'runs'}"]
