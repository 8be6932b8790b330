"""`srl sweep` on a real local Ray instance: the smoke grid's runs and their table, curves and stats; a finished
sweep relaunched starts nothing; a worker killed mid-run is retried and its run resumes from its checkpoint; a
sweep interrupted and relaunched ends with complete, duplicate-free logs; grid files with bad input."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from srl.errors import UserError
from srl.sweep.grid import load_grid, parse_only

pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[1]
TINY_STATES = ["obs=states", "frame_stack=1", "num_seed_frames=500", "max_episode_frames=250",
               "eval_every_frames=500", "num_eval_episodes=1", "checkpoint_every_frames=500", "batch_size=32",
               "hidden_dim=32", "feature_dim=16", "replay_buffer_size=5000"]


def srl(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "srl.cli", *args], capture_output=True, text=True, cwd=ROOT,
                          **kwargs)


def eval_frames(run_dir):
    with open(Path(run_dir) / "eval.csv", newline="") as f:
        return [int(float(r["frame"])) for r in csv.DictReader(f)]


def write_grid(path, frames, seeds=(1,), agents=("drqv2",)):
    path.write_text(f"""description: one longer run, to be interrupted
axes:
  task: [dmc/cartpole_swingup]
  agent: [{', '.join(agents)}]
  seed: [{', '.join(map(str, seeds))}]
overrides: [{', '.join(TINY_STATES)}, num_train_frames={frames}]
resources: {{cpus: 1, gpus: 0, memory_gb: 1}}
""")
    return path


@pytest.fixture
def stale_ray_address_env():
    """An environment whose Ray address file names a head that is gone, as a `ray start --head` killed without
    `ray stop` leaves it: a sweep without --address must still start its own instance, not wait on the dead one
    (CI once spent 12 minutes a test doing that)."""
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short, as Ray's socket paths must fit in 107 bytes
    os.mkdir(os.path.join(temp, "ray"))
    Path(temp, "ray", "ray_current_cluster").write_text("127.0.0.1:9\n")
    yield {key: value for key, value in os.environ.items() if key != "RAY_ADDRESS"} | {"RAY_TMPDIR": temp}
    shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow
def test_the_smoke_grid_runs_on_local_ray_and_a_relaunch_starts_nothing(tmp_path, stale_ray_address_env, capsys):
    from conftest import cli_here

    runs = tmp_path / "runs"
    done = srl("sweep", "experiment=smoke", f"--runs-dir={runs}", "--progress-every=2", env=stale_ray_address_env,
               timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "2 of 2 runs to go on Ray" in done.stdout and "2 done, 0 running, 0 queued, 0 failed" in done.stdout
    grid = load_grid("smoke", runs)
    for run in grid.runs:
        assert eval_frames(run.run_dir) == [0, 500, 1000, 1500]
    written = {p: p.stat().st_mtime_ns for p in runs.rglob("*") if p.is_file()}
    again = srl("sweep", "experiment=smoke", f"--runs-dir={runs}")
    assert again.returncode == 0 and "all 2 runs are finished; nothing to start" in again.stdout
    assert {p: p.stat().st_mtime_ns for p in runs.rglob("*") if p.is_file()} == written
    smoke = runs / "smoke"
    table = cli_here(capsys, "table", smoke)
    assert table.returncode == 0 and "| drqv2 |" in table.stdout and "| srl |" in table.stdout
    assert cli_here(capsys, "plot", smoke).returncode == 0 and (smoke / "curves.png").is_file()
    stats = cli_here(capsys, "stats", smoke, "--reps", "200")
    assert stats.returncode == 0 and (smoke / "profiles.png").is_file(), stats.stderr


def training_processes(runs_dir):
    """pid -> parent pid of the `srl train` processes writing under ``runs_dir``."""
    found = {}
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes().split(b"\0")
            stat = (proc / "stat").read_text()
        except OSError:
            continue
        if b"train" in cmdline and f"runs_dir={runs_dir}".encode() in cmdline:
            found[int(proc.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    return found


def wait_for(condition, timeout, what):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if condition():
            return
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
def test_a_worker_killed_mid_run_is_retried_and_the_run_resumes(tmp_path):
    grid = write_grid(tmp_path / "long.yaml", frames=4000)
    runs = tmp_path / "runs"
    sweep = subprocess.Popen([sys.executable, "-m", "srl.cli", "sweep", f"experiment={grid}", f"--runs-dir={runs}",
                              "--progress-every=1"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             cwd=ROOT)
    run = load_grid(str(grid), runs).runs[0]
    try:
        wait_for(lambda: (run.run_dir / "checkpoint.pt").exists() and len(eval_frames(run.run_dir)) >= 2, 180,
                 "the first checkpoint")
        (pid, worker), = training_processes(runs).items()
        os.kill(worker, signal.SIGKILL)  # the Ray worker; its `srl train` dies with it
        wait_for(lambda: not Path(f"/proc/{pid}").exists(), 10, "the training process to die with its worker")
        output, _ = sweep.communicate(timeout=300)
    finally:
        sweep.kill()
    assert sweep.returncode == 0, output
    info = json.loads((run.run_dir / "run_info.json").read_text())
    assert info["resumed_from_frame"] and info["resumed_from_frame"] >= 500  # resumed, not restarted
    assert eval_frames(run.run_dir) == list(range(0, 4001, 500))  # every evaluation once, none lost


@pytest.mark.slow
def test_an_interrupted_sweep_relaunched_completes_every_run_once(tmp_path):
    """Ctrl-C, then SIGTERM on the relaunch: both stop it resumably, and the last launch ends every run once."""
    grid = write_grid(tmp_path / "two.yaml", frames=4000, seeds=(1, 2))
    runs = tmp_path / "runs"
    command = [sys.executable, "-m", "srl.cli", "sweep", f"experiment={grid}", f"--runs-dir={runs}"]
    # As from a terminal: a test run in the background inherits SIGINT ignored, and Python keeps it so.
    sweep = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    runs_of_grid = load_grid(str(grid), runs).runs
    try:
        wait_for(lambda: any((r.run_dir / "checkpoint.pt").exists() for r in runs_of_grid), 180, "a checkpoint")
        sweep.send_signal(signal.SIGINT)  # Ctrl-C
        output, _ = sweep.communicate(timeout=60)
    finally:
        sweep.kill()
    assert sweep.returncode == 130 and "relaunch the same command to resume" in output, output
    wait_for(lambda: not training_processes(runs), 20, "the training processes to stop")
    # Relaunched, then stopped as a cluster's scheduler stops a job: SIGTERM, once more evaluations are written.
    def evaluations():
        return sum(len(eval_frames(r.run_dir)) for r in runs_of_grid if (r.run_dir / "eval.csv").exists())

    written = evaluations()
    sweep = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    try:
        wait_for(lambda: evaluations() > written + 1, 180, "an evaluation after the relaunch")
        sweep.terminate()
        output, _ = sweep.communicate(timeout=60)
    finally:
        sweep.kill()
    assert sweep.returncode == 143 and "relaunch the same command to resume" in output, output
    wait_for(lambda: not training_processes(runs), 20, "the training processes to stop")
    again = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    assert again.returncode == 0, again.stdout + again.stderr
    for run in runs_of_grid:
        assert eval_frames(run.run_dir) == list(range(0, 4001, 500))


def test_grid_files_with_bad_input_get_one_sentence(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("axes:\n  tsk: [dmc/walker_walk]\n  seed: [1]\n")
    with pytest.raises(UserError, match="axis 'tsk' is not a config key"):
        load_grid(str(bad))
    bad.write_text("axes:\n  task: [dmc/no_such_task]\n")
    with pytest.raises(UserError, match="does not compose: unknown task 'dmc/no_such_task'"):
        load_grid(str(bad))
    bad.write_text("axes:\n  seed: [1, 1]\n")
    with pytest.raises(UserError, match="two runs would share"):
        load_grid(str(bad))
    bad.write_text("axes:\n  seed: [1]\nresource: {cpus: 1}\n")
    with pytest.raises(UserError, match="unknown section 'resource'"):
        load_grid(str(bad))


@pytest.mark.slow
def test_an_unknown_grid_on_the_command_line_is_one_sentence():
    failed = srl("sweep", "experiment=no_such_grid")
    assert failed.returncode == 2 and failed.stderr.count("\n") == 1
    assert "no experiment grid 'no_such_grid'" in failed.stderr and "smoke" in failed.stderr


@pytest.mark.slow
def test_the_paper_grids_compose_with_their_variants_apart():
    fig12 = load_grid("fig12")
    assert len(fig12.runs) == 2 * 3 * 7 * 10 and fig12.resources.cpus == 1
    dirs = {run.run_dir for run in fig12.runs}
    assert Path("runs/fig12/noise_dims2_kemertas_nonorm/gym/sparse_pendulum/kemertas_sac/seed7") in dirs
    nonorm = next(r.cfg for r in fig12.runs if r.variant == "noise_dims3_kemertas_nonorm")
    assert nonorm.backbone.name == "sac" and not nonorm.kemertas.max_norm and nonorm.noise_dims == 3
    table4 = load_grid("table4")
    assert len(table4.runs) == 8 * 4 * 3 and table4.resources.gpus == 0.5
    assert Path("runs/table4/adroit/hammer/drm/seed3") in {run.run_dir for run in table4.runs}
    assert len(load_grid("dmc").runs) == 4 * 4 * 3


@pytest.mark.slow
def test_the_learning_benchmarks_are_grids_of_their_own():
    sizes = {"objective_learning": 3 * 3, "gym_learning": 3 * 2 * 2 * 2, "fig12_cpu": 5 * 2 * 2 * 7, "srl_readings": 10 * 3 * 21, "fidelity": 5 * 2 * 6, "bf16": 3 * 2}
    for name, size in sizes.items():
        grid = load_grid(name)
        assert len(grid.runs) == size and grid.resources.cpus == 1, name
    cpu = next(r.cfg for r in load_grid("fig12_cpu").runs if r.variant == "pendulum_noise_dims2_kemertas_nonorm")
    assert (cpu.task_name, cpu.num_train_frames, cpu.batch_size, cpu.backbone.name) == (
        "gym/sparse_pendulum", 12000, 128, "sac")
    assert cpu.stddev_schedule is None and not cpu.kemertas.max_norm and cpu.extras.ir and cpu.extras.id
    screen = load_grid("srl_readings", only={"task": {"quickstart"}, "seed": {"1", "2", "3"}}).runs
    assert len(screen) == 3 * 21 and {(r.cfg.task_name, r.cfg.num_train_frames) for r in screen} == {
        ("dmc/cartpole_swingup", 60000)}
    # RevBis beside the other readings at their batch; its code's 1024 is a reading of its own (decision 54)
    assert {r.variant: r.cfg.batch_size for r in screen if r.cfg.agent.name == "revbis"} == {
        "revbis": 256, "revbis_b1024": 1024}
    sparse = next(r.cfg for r in load_grid("srl_readings").runs if r.variant == "margin_only"
                  and r.cfg.task_name == "dmc/cartpole_swingup_sparse")
    assert (sparse.num_train_frames, sparse.obs, sparse.srl.target, sparse.agent.name) == (
        100000, "states", "margin_only", "srl")
    states = load_grid("family_states")
    assert len(states.runs) == 3 * 4 * 3 * 8
    ar1 = next(r.cfg for r in states.runs if r.variant == "ar1" and r.cfg.agent.name == "rap")
    assert (ar1.noise_dims, ar1.noise_kind, ar1.backbone.name, ar1.obs) == (2, "ar1", "sac", "states")
    assert "noise_scale=3" in ar1.ood_eval
    pixels = load_grid("family_pixels")
    assert len(pixels.runs) == 3 * 4 * 2 * 8
    assert {r.cfg.background for r in pixels.runs} == {"none", "shapes"}
    precisions = {r.cfg.precision for r in load_grid("bf16").runs}
    assert precisions == {"fp32", "bf16"}


@pytest.mark.slow
def test_a_slice_of_a_grid_has_the_runs_and_directories_it_has_in_the_whole(tmp_path):
    grid = tmp_path / "sliced.yaml"
    grid.write_text(f"""axes:
  seed: [1, 2, 3]
  setting:
    short: [num_train_frames=1000]
    long: [num_train_frames=2000]
  agent: [drqv2, srl, dbc]
overrides: [task=dmc/cartpole_swingup, {', '.join(TINY_STATES)}]
""")
    whole = {run.run_dir: run.cfg for run in load_grid(str(grid)).runs}
    part = load_grid(str(grid), only=parse_only(["seed=2,3", "setting=long", "agent=dbc", "agent=srl"])).runs
    assert len(whole) == 18 and len(part) == 2 * 1 * 2
    assert {(r.cfg.seed, r.cfg.num_train_frames, r.cfg.agent.name) for r in part} == {
        (s, 2000, a) for s in (2, 3) for a in ("srl", "dbc")}
    for run in part:  # the same directory and configuration as in the whole grid
        assert run.run_dir in whole and whole[run.run_dir] == run.cfg
    with pytest.raises(UserError, match="has no axis 'task'; its axes are seed, setting, agent"):
        load_grid(str(grid), only=parse_only(["task=dmc/walker_walk"]))
    with pytest.raises(UserError, match="axis 'setting' .* has no entry 'medium'; its entries are short, long"):
        load_grid(str(grid), only=parse_only(["setting=medium"]))
    with pytest.raises(UserError, match="is not AXIS=VALUE"):
        parse_only(["seed"])


def test_the_progress_line_counts_a_restarted_run_from_where_it_restarted(tmp_path):
    """A run started over (no checkpoint, or an earlier one) rewrites train.csv from there: its frames count from the
    restart, not negative against the frame it had reached before."""
    from srl.sweep.runner import FramesGained

    header = "frame,step,update\n"
    resumed, restarted = tmp_path / "resumed", tmp_path / "restarted"
    for run_dir, frame in ((resumed, 3000), (restarted, 5000)):
        run_dir.mkdir()
        (run_dir / "train.csv").write_text(header + f"{frame},{frame},{frame}\n")
    gained = FramesGained([resumed, restarted, tmp_path / "not_started"])
    assert gained() == 0
    (resumed / "train.csv").write_text(header + "3000,3000,3000\n3400,3400,3400\n")
    (restarted / "train.csv").write_text(header + "100,100,100\n")  # started over: 5000 -> 100
    assert gained() == 400
    (restarted / "train.csv").write_text(header + "100,100,100\n700,700,700\n")
    (tmp_path / "not_started").mkdir()
    (tmp_path / "not_started" / "train.csv").write_text(header + "50,50,50\n")
    assert gained() == 400 + 600 + 50
