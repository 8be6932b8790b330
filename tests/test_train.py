"""Whole runs through the real trainer, dm_control pixels and files on disk."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from omegaconf import OmegaConf

from srl.config import load_config
from srl.training import checkpoint
from srl.training.trainer import Trainer

TIMING = {"fps", "total_time", "frames_per_hour", "time_env", "time_render", "time_act", "time_update"}


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def without_timing(table):
    return [{k: v for k, v in row.items() if k not in TIMING} for row in table]


def srl(args, **kwargs):
    return subprocess.run([sys.executable, "-m", "srl.cli", "train", "--quiet", *args], capture_output=True,
                          text=True, timeout=600, **kwargs)


def srl_here(capsys, args):
    from conftest import cli_here

    return cli_here(capsys, "train", "--quiet", *args)


@pytest.mark.slow
def test_a_tiny_run_writes_its_files(tiny):
    run_dir = Trainer(load_config(tiny + ["save_video=true"]), quiet=True).run()
    train, evals = rows(run_dir / "train.csv"), rows(run_dir / "eval.csv")
    assert [int(r["frame"]) for r in train] == [100, 200, 300, 400, 500, 600]
    for column in ("frame", "step", "update", "episode", "episode_reward", "fps", "total_time", "critic_loss",
                   "actor_loss", "buffer_size"):
        assert column in train[0]
    assert int(train[-1]["step"]) == 300 and int(train[-1]["episode"]) == 6
    assert int(train[-1]["update"]) == (300 - 50) // 2
    assert [int(r["frame"]) for r in evals] == [0, 200, 400, 600]
    assert all(float(r["episode_length"]) == 100 for r in evals)
    saved = OmegaConf.load(run_dir / "config.yaml")
    assert saved.batch_size == 8 and saved.task_name == "dmc/cartpole_balance"
    info = json.loads((run_dir / "run_info.json").read_text())
    assert {"srl-bisim", "torch", "mujoco", "dm_control"} <= set(info["packages"]) and info["git_revision"]
    assert info["distribution"] == "srl-bisim"  # the index's "srl" is an unrelated 2016 package
    assert info["render"] == {"fast_render": True, "msaa": False, "gl": os.environ["MUJOCO_GL"]}
    assert any((run_dir / "tb").iterdir())
    import imageio.v3 as iio

    video = iio.imread(run_dir / "videos" / "eval_0.gif", index=None)  # the first evaluation episode at 256 px
    assert video.shape[:3] == (51, 256, 256) and len({frame.tobytes() for frame in video}) > 1  # reset + 50 steps
    state = checkpoint.load(run_dir / "checkpoint.pt")
    assert state["counters"]["step"] == 300 and state["buffer"]["num_written"] == 306
    assert str(run_dir).endswith("cartpole_balance/drqv2/seed1")


@pytest.mark.slow
@pytest.mark.parametrize("envs", [[], ["num_envs=2"]], ids=["one_env", "two_envs"])
def test_a_killed_run_resumes_to_the_same_weights_and_logs(tiny, tmp_path, envs):
    args = tiny + envs + ["experiment=killed"]
    # One thread in every process: the resumed run and the reference run side by side, two threads each on two
    # cores, spent more than half of this test's minute and a half waiting on each other.
    one_thread = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen([sys.executable, "-m", "srl.cli", "train", "--quiet", *args],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=one_thread)
    killed_dir = tmp_path / "runs" / "killed" / "dmc" / "cartpole_balance" / "drqv2" / "seed1"
    deadline = time.time() + 300
    while not (killed_dir / "checkpoint.pt").exists() and process.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # let it run on past the checkpoint, into work that will be lost
    assert process.poll() is None, "the run ended before it could be killed"
    process.send_signal(signal.SIGKILL)
    process.wait()
    interrupted = checkpoint.load(killed_dir / "checkpoint.pt")["counters"]["step"]
    assert 0 < interrupted < 300
    # The resumed run in its process and the uninterrupted one in this, side by side: each is seeded on its own.
    resumed_run = subprocess.Popen([sys.executable, "-m", "srl.cli", "train", "--quiet", *args],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=one_thread)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        reference = Trainer(load_config(tiny + envs + ["experiment=whole"]), quiet=True).run()
    finally:
        torch.set_num_threads(threads)
    _, stderr = resumed_run.communicate(timeout=600)
    assert resumed_run.returncode == 0, stderr
    whole, resumed = checkpoint.load(reference / "checkpoint.pt"), checkpoint.load(killed_dir / "checkpoint.pt")
    for part in ("encoder", "actor", "critic", "critic_target", "encoder_opt", "critic_opt"):
        flat_a, flat_b = _flatten(whole["agent"][part]), _flatten(resumed["agent"][part])
        assert flat_a.keys() == flat_b.keys()
        for key in flat_a:
            assert torch.equal(flat_a[key], flat_b[key]) or (flat_a[key].isnan().all() and flat_b[key].isnan().all()), \
                f"{part}.{key} differs after resuming"
    for name in ("train.csv", "eval.csv"):
        assert without_timing(rows(reference / name)) == without_timing(rows(killed_dir / name)), name
    # Both sittings are on record, each with its machine: a resume keeps the first's, it does not overwrite it.
    sittings = json.loads((killed_dir / "run_info.json").read_text())["sittings"]
    action_repeat = OmegaConf.load(killed_dir / "config.yaml").action_repeat
    assert [s["from_frame"] for s in sittings] == [0, interrupted * action_repeat]
    assert [s["machine"]["torch_threads"] for s in sittings] == [1, 1]
    assert all(s["machine"]["isa"] == torch.backends.cpu.get_cpu_capability() for s in sittings)


def _flatten(tree, prefix=""):
    out = {}
    if isinstance(tree, dict):
        for key, value in tree.items():
            out.update(_flatten(value, f"{prefix}{key}."))
    elif isinstance(tree, (list, tuple)):
        for index, value in enumerate(tree):
            out.update(_flatten(value, f"{prefix}{index}."))
    else:
        out[prefix] = tree if isinstance(tree, torch.Tensor) else torch.tensor(float("nan") if tree is None else tree)
    return out


@pytest.mark.slow
def test_a_corrupted_checkpoint_is_one_sentence_and_is_kept(tiny, tmp_path):
    run_dir = Trainer(load_config(tiny + ["num_train_frames=200"]), quiet=True).run()
    path = run_dir / "checkpoint.pt"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    result = srl(tiny + ["num_train_frames=400"])
    assert result.returncode == 2
    assert result.stderr.startswith("srl: error: the checkpoint") and "cannot be read" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert path.read_bytes() == data[: len(data) // 2]


@pytest.mark.slow
def test_a_pickled_object_in_a_checkpoint_is_not_executed(tiny, tmp_path):
    run_dir = Trainer(load_config(tiny + ["num_train_frames=200"]), quiet=True).run()
    marker = tmp_path / "pwned"
    torch.save({"format": 1, "evil": _Exploit(str(marker))}, run_dir / "checkpoint.pt")
    result = srl(tiny + ["num_train_frames=400"])
    assert result.returncode == 2 and "cannot be read" in result.stderr
    assert not marker.exists()


class _Exploit:
    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


@pytest.mark.slow
def test_a_non_finite_loss_stops_with_one_sentence_and_keeps_the_checkpoint(tiny):
    # Updates start after the frame-200 checkpoint; an absurd learning rate then blows the weights up.
    args = tiny + ["num_seed_frames=300", "lr=1e30", "num_train_frames=2000"]
    result = srl(args)
    assert result.returncode == 1, result.stderr
    assert result.stderr.startswith("srl: stopped: ") and "became" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    run_dir = load_config(args)
    state = checkpoint.load(os.path.join(run_dir.runs_dir, "default/dmc/cartpole_balance/drqv2/seed1/checkpoint.pt"))
    assert state["counters"]["step"] == 100 and state["agent"]["num_updates"] == 0


@pytest.mark.slow
def test_relaunching_with_other_settings_is_refused(tiny, capsys):
    Trainer(load_config(tiny + ["num_train_frames=200"]), quiet=True).run()
    result = srl_here(capsys, tiny + ["num_train_frames=200", "batch_size=16"])
    assert result.returncode == 2 and "batch_size: 8 -> 16" in result.stderr
    extended = srl_here(capsys, tiny + ["num_train_frames=400"])  # a longer budget is the same run, resumed
    assert extended.returncode == 0, extended.stderr
    run_dir = load_config(tiny)
    path = os.path.join(run_dir.runs_dir, "default/dmc/cartpole_balance/drqv2/seed1/checkpoint.pt")
    assert checkpoint.load(path)["counters"]["step"] == 200
    written = os.stat(path).st_mtime_ns
    again = srl_here(capsys, tiny + ["num_train_frames=400"])  # complete: nothing to do, nothing rewritten
    assert again.returncode == 0 and os.stat(path).st_mtime_ns == written


@pytest.mark.slow
@pytest.mark.parametrize("obs", ["pixels", "states"])
def test_seeded_runs_repeat_bit_for_bit(tiny, obs):
    overrides = tiny + [f"obs={obs}", "num_train_frames=300", "save_checkpoint=true"]
    first = Trainer(load_config(overrides + ["experiment=a"]), quiet=True).run()
    second = Trainer(load_config(overrides + ["experiment=b"]), quiet=True).run()
    a, b = checkpoint.load(first / "checkpoint.pt"), checkpoint.load(second / "checkpoint.pt")
    for key, value in _flatten(a["agent"]["encoder"]).items():
        assert torch.equal(value, _flatten(b["agent"]["encoder"])[key])
    assert without_timing(rows(first / "train.csv")) == without_timing(rows(second / "train.csv"))


DIAGNOSTICS = {"srl": ("srl_loss", "latent_distance", "bisim_target", "bisim_margin", "f_theta", "model_error",
                       "latent_norm", "srl_model_loss"),
               "dbc": ("dbc_loss", "latent_distance", "bisim_target", "bisim_margin", "model_error", "latent_norm",
                       "dbc_transition_loss", "dbc_reward_loss")}


@pytest.mark.slow
@pytest.mark.parametrize("agent", ["srl", "dbc"])
@pytest.mark.parametrize("obs", ["pixels", "states"])
def test_objectives_train_on_dmc_and_log_their_diagnostics(tiny, agent, obs):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run_dir = Trainer(load_config(tiny + [f"agent={agent}", f"obs={obs}", "num_train_frames=400"]), quiet=True).run()
    train = rows(run_dir / "train.csv")
    assert str(run_dir).endswith(f"cartpole_balance/{agent}/seed1") and int(train[-1]["frame"]) == 400
    updated = [r for r in train if r["critic_loss"]]
    assert len(updated) == 3
    for column in DIAGNOSTICS[agent]:
        values = [float(r[column]) for r in updated]
        assert all(torch.isfinite(torch.tensor(values))), column
    assert all(float(r["latent_distance"]) > 0 and float(r["latent_norm"]) > 0 for r in updated)
    events = EventAccumulator(str(run_dir / "tb")).Reload()
    assert {f"train/{c}" for c in DIAGNOSTICS[agent]} <= set(events.Tags()["scalars"])


@pytest.mark.slow
def test_an_srl_run_extended_from_its_checkpoint_equals_one_run_straight_through(tiny):
    overrides = tiny + ["agent=srl", "obs=states"]
    straight = Trainer(load_config(overrides + ["experiment=straight", "num_train_frames=400"]), quiet=True).run()
    Trainer(load_config(overrides + ["experiment=extended", "num_train_frames=200"]), quiet=True).run()
    extended = Trainer(load_config(overrides + ["experiment=extended", "num_train_frames=400"]), quiet=True).run()
    a, b = checkpoint.load(straight / "checkpoint.pt"), checkpoint.load(extended / "checkpoint.pt")
    for part in ("encoder", "critic", "objectives", "objective_opt"):
        flat_a, flat_b = _flatten(a["agent"][part]), _flatten(b["agent"][part])
        assert flat_a.keys() == flat_b.keys(), part
        for key in flat_a:  # None options flatten to NaN
            assert torch.equal(flat_a[key], flat_b[key]) or (flat_a[key].isnan().all() and flat_b[key].isnan().all()), \
                f"{part}.{key} differs"
    assert without_timing(rows(straight / "train.csv")) == without_timing(rows(extended / "train.csv"))


@pytest.mark.slow
def test_a_run_from_an_older_version_resumes_and_nested_keys_are_compared(tiny, capsys):
    overrides = tiny + ["agent=srl", "obs=states"]
    run_dir = Trainer(load_config(overrides + ["num_train_frames=200"]), quiet=True).run()
    saved = OmegaConf.load(run_dir / "config.yaml")
    del saved["eval_sparse"]  # keys a later version added, at their defaults
    del saved["dbc"]
    OmegaConf.save(saved, run_dir / "config.yaml")
    changed = srl_here(capsys, overrides + ["num_train_frames=200", "srl.T=3"])
    assert changed.returncode == 2 and "srl.T: 2 -> 3" in changed.stderr
    extended = srl_here(capsys, overrides + ["num_train_frames=400"])
    assert extended.returncode == 0, extended.stderr
    assert checkpoint.load(run_dir / "checkpoint.pt")["counters"]["step"] == 200


@pytest.mark.slow
@pytest.mark.parametrize("task,column", [("metaworld/pick-place", "success_rate"), ("adroit/pen", "goal_held_rate")])
def test_srl_trains_on_the_robotics_suites_and_logs_success(tiny, task, column):
    overrides = [o for o in tiny if not o.startswith("task=")] + [f"task={task}", "agent=srl",
                                                                  "num_train_frames=400"]
    run_dir = Trainer(load_config(overrides), quiet=True).run()
    evals = rows(run_dir / "eval.csv")
    assert [int(r["frame"]) for r in evals] == [0, 200, 400]
    assert all(float(r["success_rate"]) in (0.0, 1.0) and column in r for r in evals)  # one episode each
    assert float(rows(run_dir / "train.csv")[-1]["srl_loss"]) >= 0
    if task.startswith("adroit"):  # the preset fuses the hand state, and the buffer keeps one per frame
        state = checkpoint.load(run_dir / "checkpoint.pt")
        assert any(key.startswith("fusion.state_encoder") for key in state["agent"]["actor"])
        hand = state["buffer"]["proprio"]
        assert hand.shape == (state["buffer"]["obs"].shape[0], 24) and hand.std(0).gt(0).sum() >= 20


def test_robotics_keys_are_refused_elsewhere_with_one_sentence():
    from srl.errors import UserError

    with pytest.raises(UserError, match="reward=sparse applies to the metaworld and adroit suites only"):
        load_config(["task=dmc/walker_walk", "reward=sparse"])
    with pytest.raises(UserError, match="dense_raw .* adroit tasks only"):
        load_config(["task=metaworld/pick-place", "reward=dense_raw"])
    with pytest.raises(UserError, match="reward=shaped is not one of"):
        load_config(["task=adroit/pen", "reward=shaped"])
    with pytest.raises(UserError, match="proprio=true fuses Adroit's hand state; dmc/walker_walk has none"):
        load_config(["task=dmc/walker_walk", "proprio=true"])
    assert load_config(["task=adroit/hammer"]).proprio
    assert not load_config(["task=adroit/hammer", "proprio=false"]).proprio
    with pytest.raises(UserError, match="already holds it: pass proprio=false with obs=states"):
        load_config(["task=adroit/hammer", "obs=states"])
    assert load_config(["task=adroit/hammer", "obs=states", "proprio=false"]).obs == "states"


def test_an_adroit_run_from_before_the_reward_rescale_is_not_resumed(tmp_path):
    from srl.errors import UserError
    from srl.training.trainer import run_directory

    cfg = load_config(["task=adroit/pen", f"runs_dir={tmp_path}"])
    run_dir = run_directory(cfg)
    run_dir.mkdir(parents=True)
    old = OmegaConf.to_container(cfg)
    del old["proprio"]  # what a run of the version before the hand-state fusion and the rescale saved
    OmegaConf.save(OmegaConf.create(old), run_dir / "config.yaml")
    with pytest.raises(UserError, match="not yet on DrM's scale: pass experiment=<new name>"):
        Trainer(cfg, quiet=True)._check_run_dir()


@pytest.mark.slow
def test_a_trainer_handed_its_parts_runs_as_one_that_builds_them(tiny):
    """The parts (environments, agent, replay) built outside the trainer, or swapped for a user's own, give the
    run a trainer that builds them itself makes, row for row."""
    from srl.training.parts import build_parts, resolve_device

    built = Trainer(load_config(tiny + ["experiment=built", "num_train_frames=300"]), quiet=True).run()
    cfg = load_config(tiny + ["experiment=handed", "num_train_frames=300"])
    parts = build_parts(cfg, resolve_device(cfg.device))
    handed = Trainer(cfg, quiet=True, parts=parts).run()
    for table in ("train.csv", "eval.csv"):
        assert without_timing(rows(built / table)) == without_timing(rows(handed / table))
