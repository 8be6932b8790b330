"""The Python API: srl.train is a function help() can read, runs what `srl train` runs (row for row) and leaves a
notebook's generators as they were; srl.load gives the checkpointed agent, acting on the frames gymnasium's
FrameStackObservation hands it; bad input is the command line's one sentence."""

import inspect
import os
import pickletools
import pydoc
import random
import subprocess
import sys
import typing
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

import srl
from srl.api import overrides_of
from srl.config import load_config
from srl.errors import UserError
from srl.training.trainer import Trainer
from test_train import rows, without_timing

ROOT = Path(__file__).resolve().parents[1]
TINY = dict(task="gym/continuous_cartpole", backbone="sac", num_train_frames=400, num_seed_frames=200,
            eval_every_frames=200, num_eval_episodes=2, batch_size=16, hidden_dim=16, feature_dim=8,
            sac={"burst": False})


def test_overrides_flatten_as_the_command_line_spells_them():
    assert overrides_of("srl", "dmc/walker_walk", 3, batch_size=512, srl={"T": 3, "eps_mode": "nll"},
                        use_tb=False, ood_eval="", **{"extras.ir": None}) == [
        "agent=srl", "task=dmc/walker_walk", "seed=3", "batch_size=512", "srl.T=3", "srl.eps_mode=nll",
        "use_tb=false", "ood_eval=", "extras.ir=null"]


@pytest.mark.slow
def test_srl_train_is_srl_train_row_for_row(tmp_path):
    run = srl.train(agent="srl", seed=2, runs_dir=tmp_path / "api", **TINY)
    keys = overrides_of("srl", seed=2, runs_dir=tmp_path / "cli", **TINY)
    done = subprocess.run([sys.executable, "-m", "srl.cli", "train", *keys, "--quiet"], capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    cli = tmp_path / "cli" / "default" / "gym" / "continuous_cartpole" / "srl_sac" / "seed2"
    assert run.path == tmp_path / "api" / "default" / "gym" / "continuous_cartpole" / "srl_sac" / "seed2"
    for name in ("eval.csv", "train.csv"):
        assert without_timing(rows(run.path / name)) == without_timing(rows(cli / name)), name
    assert run.evals[0]["frame"] == 0 and run.evals[-1]["frame"] >= 400 and run.config.seed == 2  # at episode ends
    assert list(run.table()["episode_reward"]) == [r["episode_reward"] for r in run.evals]


@pytest.mark.slow
def test_a_loaded_agent_acts_as_the_checkpointed_one(tmp_path):
    trainer = Trainer(load_config(overrides_of("srl", seed=1, runs_dir=tmp_path, **TINY)), quiet=True)
    run_dir = trainer.run()
    policy = srl.load(run_dir)
    observations = np.random.default_rng(0).normal(size=(8, 4)).astype(np.float32)
    for obs in observations:
        expected = trainer.agent.act(obs, step=10**9, eval_mode=True)
        np.testing.assert_array_equal(policy.act(obs), expected)
    assert policy.config.agent.name == "srl"


@pytest.mark.slow
def test_kept_weights_load_by_the_name_the_run_gave_them_from_any_folder(tmp_path, monkeypatch):
    run = srl.train(agent="srl", seed=1, runs_dir=tmp_path / "runs", keep_weights_every_frames=200, **TINY)
    kept = sorted(path.name for path in (run.path / "weights").iterdir())
    assert kept[0] == "frame_000000000.pt" and all(len(name) == len("frame_000000000.pt") for name in kept)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the relative name is the run's, not the notebook's folder's
    first = srl.load(run.path, weights=f"weights/{kept[0]}")
    same = srl.load(run.path, weights=run.path / "weights" / kept[0])
    final = srl.load(run.path)
    obs = np.random.default_rng(0).normal(size=4).astype(np.float32)
    np.testing.assert_array_equal(first.act(obs), same.act(obs))
    assert not np.array_equal(first.act(obs), final.act(obs))  # frame 0's untrained weights, not the checkpoint's
    with pytest.raises(UserError, match=f"no weights file weights/frame_200.pt .*{kept[1]}"):
        srl.load(run.path, weights="weights/frame_200.pt")


def test_a_kept_weights_name_reads_the_runs_own_file_before_one_from_here(tmp_path, monkeypatch):
    from omegaconf import OmegaConf

    import srl.analysis.trained as trained

    run, elsewhere = tmp_path / "run", tmp_path / "elsewhere"
    for folder in (run, elsewhere):
        (folder / "weights").mkdir(parents=True)
    OmegaConf.save(load_config(["task=gym/continuous_cartpole", "backbone=sac", "hidden_dim=16", "feature_dim=8"]),
                   run / "config.yaml")
    for folder in (run, elsewhere):  # the notebook's folder holds a file of the same name (another run's, say)
        (folder / "weights" / "frame_000000200.pt").write_bytes(b"")
    monkeypatch.chdir(elsewhere)
    read = []

    def load(path):
        read.append(Path(path).resolve())
        raise UserError("read")

    monkeypatch.setattr(trained.checkpoint, "load", load)
    with pytest.raises(UserError, match="read"):
        srl.load(run, weights="weights/frame_000000200.pt")
    assert read == [(run / "weights" / "frame_000000200.pt").resolve()]
    # a missing one names the kept files as they are passed, so that the one named reads
    with pytest.raises(UserError, match=r"\(weights/frame_000000200\.pt\)$"):
        srl.load(run, weights="weights/frame_200.pt")


def test_srl_train_is_a_function_with_a_signature_and_hints():
    import srl.training.trainer  # noqa: F401  (the loop's package, imported, shadows nothing)

    assert inspect.isfunction(srl.train) and srl.train.__module__ == "srl.api"
    assert list(inspect.signature(srl.train).parameters) == ["agent", "task", "seed", "quiet", "keys"]
    page = pydoc.plain(pydoc.render_doc(srl.train))
    assert ("train(agent: 'str | None' = None, task: 'str | None' = None, seed: 'int | None' = None, "
            "quiet: 'bool' = True, **keys: 'Any') -> 'Run'") in page
    assert "Returns:" in page and "absolute path" in page and "UserError" in page
    assert typing.get_type_hints(srl.train)["return"] is srl.Run
    assert typing.get_type_hints(srl.load)["return"] is srl.Policy
    assert typing.get_type_hints(srl.Policy.predict)["return"] == tuple[np.ndarray, None]
    assert set(typing.get_type_hints(srl.Run)) == {"path", "config", "evals"}
    assert (Path(srl.__file__).parent / "py.typed").is_file()


def draws():
    return random.random(), np.random.random(), torch.rand(1).item()


def globals_of(checkpoint):
    """The module.name of every global the checkpoint's pickle names (torch's tensor rebuilders, an OrderedDict)."""
    with zipfile.ZipFile(checkpoint) as archive:
        pickle = archive.read(next(n for n in archive.namelist() if n.endswith("data.pkl")))
    return {arg.replace(" ", ".") for op, arg, _ in pickletools.genops(pickle) if op.name == "GLOBAL"}


@pytest.mark.slow
def test_a_notebooks_state_is_left_alone_and_the_path_is_absolute(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    random.seed(11), np.random.seed(12), torch.manual_seed(13)
    expected = draws()
    random.seed(11), np.random.seed(12), torch.manual_seed(13)
    run = srl.train(agent="srl", seed=4, runs_dir="relative", **TINY)  # seeds all three with 4 as it trains
    assert draws() == expected  # the caller's generators go on where they were
    assert run.path.is_absolute() and run.path == tmp_path / "relative/default/gym/continuous_cartpole/srl_sac/seed4"
    random.seed(11), np.random.seed(12), torch.manual_seed(13)
    policy = srl.load(os.path.relpath(run.path))  # building its networks seeds torch too
    assert draws() == expected and policy.path == run.path
    # A run directory names no srl module, so moving srl's code (srl/train -> srl/training) leaves it loadable.
    assert not any(name.startswith("srl") for name in globals_of(run.path / "checkpoint.pt"))
    assert "srl." not in (run.path / "config.yaml").read_text()


@pytest.mark.slow
def test_a_pixel_policy_acts_on_the_frames_gymnasium_stacks(tiny):
    from gymnasium.wrappers import FrameStackObservation
    import gymnasium

    from srl.envs import FrameStack

    keys = dict(key.split("=", 1) for key in tiny)
    run = srl.train(seed=1, **{**keys, "num_train_frames": 200, "eval_every_frames": 200})
    policy = srl.load(run.path)
    size = int(keys["image_size"])
    env = FrameStackObservation(gymnasium.make("srl/dmc-cartpole_balance-v0", fast_render=True, msaa=False,
                                               image_size=size), 3)
    obs, _ = env.reset(seed=0)
    stack = FrameStack(3)
    own = stack.reset(obs[-1])
    for _ in range(4):
        assert obs.shape == (3, 3, size, size)
        action, _ = policy.predict(obs, deterministic=True)
        np.testing.assert_array_equal(action, policy.act(own))  # the same as on srl's own stack of the same frames
        obs, *_ = env.step(action)
        own = stack.push(obs[-1])
    env.close()


@pytest.mark.slow  # a CLI subprocess
def test_bad_input_is_the_command_lines_one_sentence(tmp_path):
    with pytest.raises(UserError) as raised:
        srl.train(agent="nope", runs_dir=tmp_path)
    done = subprocess.run([sys.executable, "-m", "srl.cli", "train", "agent=nope"], capture_output=True, text=True,
                          cwd=ROOT)
    assert done.returncode == 2 and done.stderr.strip() == f"srl: error: {raised.value}"
    with pytest.raises(UserError, match="is not a run directory"):
        srl.load(tmp_path)


def test_srl_help_is_written_for_a_terminal(capsys):
    from srl.cli import main

    with pytest.raises(SystemExit):
        main(["--help"])
    page = capsys.readouterr().out
    assert page.startswith("usage: srl [-h] <command> ...\n\nRepresentation learning for sparse-reward RL")
    assert "``" not in page and "'srl <command> --help' tells each command's options" in " ".join(page.split())
