import contextlib
import importlib
import io
import os
import subprocess
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

import pytest  # noqa: E402

# A pixel run small enough for a test: 50-step episodes of cartpole, 64-pixel frames, tiny networks and batches.
TINY = ["task=dmc/cartpole_balance", "max_episode_frames=100", "num_seed_frames=100", "num_train_frames=600",
        "batch_size=8", "hidden_dim=32", "feature_dim=16", "replay_buffer_size=2000", "eval_every_frames=200",
        "num_eval_episodes=1", "checkpoint_every_frames=200", "fast_render=true", "msaa=false", "image_size=64"]


@pytest.fixture
def tiny(tmp_path):
    return TINY + [f"runs_dir={tmp_path / 'runs'}"]


def main_here(script, *args):
    """A benchmarks/ script's ``main(argv)`` in the test's process: what it prints, without the seconds a fresh
    interpreter spends importing torch or rliable. Each test file keeps one call of its script as a real process."""
    sys.path.insert(0, str(script.parent))
    try:
        module = importlib.import_module(script.stem)
    finally:
        sys.path.remove(str(script.parent))
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        module.main([str(arg) for arg in args])
    return printed.getvalue()


def cli_here(capsys, *args):
    """``srl <args>`` through the CLI's main in the test's process, as ``subprocess.run`` gives it: the exit status
    and what it printed, without a fresh interpreter's 4 s of imports. Bad-input tests keep the real process."""
    from srl.cli import main

    capsys.readouterr()
    code = main([str(arg) for arg in args])
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(["srl", *args], code, out, err)
