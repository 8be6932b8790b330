"""A grid's runs as Ray tasks: one ``srl train`` process per run (one rendering context each), with the
resources the grid asks for, on a local Ray instance bound to loopback or on a cluster (``--address``).

A run is skipped when its eval.csv has reached ``num_train_frames``; any other run is launched, and ``srl train``
resumes it from its checkpoint. A run whose process dies (killed, out of memory, its worker lost) is retried,
and so resumes too; one that ``srl train`` refuses or stops (bad config, a NaN) is reported and not retried.
The training process dies with its Ray worker (``PR_SET_PDEATHSIG``), so a retry never finds a twin still
writing to the run directory.
"""

import ctypes
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from srl.analysis.runs import read_evals
from srl.errors import UserError, raise_terminated


class RunCrashed(RuntimeError):
    """The training process died without saying why (a signal, the OOM killer): retried."""


class RunFailed(RuntimeError):
    """``srl train`` refused or stopped the run with a sentence (exit 1 or 2): not retried."""


def _die_with_parent():
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1


def train_process(overrides, threads):
    """Runs one ``srl train`` to the end (resuming whatever the run directory holds); raises on failure."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    visible = env.get("CUDA_VISIBLE_DEVICES", "")
    if visible and "MUJOCO_EGL_DEVICE_ID" not in env:  # render on the GPU Ray gave this run, not on GPU 0
        env["MUJOCO_EGL_DEVICE_ID"] = visible.split(",")[0]
    result = subprocess.run([sys.executable, "-m", "srl.cli", "train", *overrides, "--quiet"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_die_with_parent if sys.platform == "linux" else None)
    if result.returncode == 0:
        return 0
    message = (result.stderr.strip().splitlines() or ["no message"])[-1]
    if result.returncode in (1, 2):
        raise RunFailed(message)
    raise RunCrashed(f"exit {result.returncode}: {message}")


def frames_done(run_dir):
    """The frame of the newest train.csv row (0 before the first episode)."""
    path = Path(run_dir) / "train.csv"
    if not path.is_file():
        return 0
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - 4096))
        lines = f.read().decode(errors="replace").strip().splitlines()
    try:
        return int(float(lines[-1].split(",")[0]))
    except (IndexError, ValueError):  # only the header so far
        return 0


class FramesGained:
    """Frames trained since the sweep began, summed over its runs, for the progress line. A run that restarts from
    an earlier checkpoint, or from scratch, rewrites train.csv from there, so each run's baseline is the fewest
    frames seen so far, not the first: otherwise a restarted run counts negative frames."""

    def __init__(self, run_dirs):
        self.baselines = {Path(run_dir): frames_done(run_dir) for run_dir in run_dirs}

    def __call__(self):
        gained = 0
        for run_dir, baseline in self.baselines.items():
            now = frames_done(run_dir)
            self.baselines[run_dir] = min(baseline, now)
            gained += now - self.baselines[run_dir]
        return gained


def finished(run):
    path = run.run_dir / "eval.csv"
    if not path.is_file():
        return False
    evals = read_evals(path)
    return bool(evals) and evals[-1]["frame"] >= run.cfg.num_train_frames


def _started(run, since):
    """``srl train`` writes config.yaml whenever it starts or resumes a run."""
    path = run.run_dir / "config.yaml"
    return path.is_file() and path.stat().st_mtime >= since


def describe(grid):
    lines = [f"{grid.name}: {len(grid.runs)} runs ({' x '.join(f'{len(v)} {k}' for k, v in grid.axes.items())}), "
             f"each {grid.resources.cpus:g} CPU, {grid.resources.gpus:g} GPU, {grid.resources.memory_gb:g} GB"]
    for run in grid.runs:
        state = "finished" if finished(run) else ("resumes" if (run.run_dir / "checkpoint.pt").exists() else "new")
        lines.append(f"  {state:<9}{run.run_dir}   srl train {' '.join(run.overrides)}")
    return "\n".join(lines)


def sweep(grid, address=None, retries=3, progress_every=30.0, say=print):
    """Runs what is left of ``grid``; returns the failures as [(run, message)]."""
    todo = [run for run in grid.runs if not finished(run)]
    if not todo:
        say(f"{grid.name}: all {len(grid.runs)} runs are finished; nothing to start")
        return []
    try:
        import ray
    except ImportError:
        raise UserError('srl sweep needs Ray: pip install -e ".[sweep]"') from None
    if address:
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        except (ConnectionError, ValueError, RuntimeError) as error:
            raise UserError(f"cannot join the Ray cluster at {address} ({str(error).splitlines()[0]}): start one "
                            "with `ray start --head` (README, 'Sweeps'), or leave out --address") from None
    else:  # a private instance on this machine, reachable from nowhere else
        # Ray starts workers at niceness 15, which starves training next to any other work; runs are the work.
        os.environ.setdefault("RAY_worker_niceness", "0")
        # "local", not None: None joins whatever cluster /tmp/ray/ray_current_cluster names, and a head that died
        # without `ray stop` leaves that file behind, so the sweep would wait minutes on a dead address.
        ray.init(address="local", _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False)
    res = grid.resources
    remote = ray.remote(train_process).options(
        num_cpus=res.cpus, num_gpus=res.gpus, memory=int(res.memory_gb * 2**30) or None,
        max_retries=retries, retry_exceptions=[RunCrashed])
    threads = max(1, int(res.cpus))
    say(f"{grid.name}: {len(todo)} of {len(grid.runs)} runs to go on Ray "
        f"({ray.cluster_resources().get('CPU', 0):g} CPUs, {ray.cluster_resources().get('GPU', 0):g} GPUs)")
    started, frames_gained = time.time(), FramesGained(run.run_dir for run in todo)
    refs = {remote.remote(run.overrides, threads): run for run in todo}
    pending, done, failures, reported = list(refs), 0, [], 0.0
    # Set after ray.init, which installs its own SIGTERM handler (an abort) in this process.
    before = signal.signal(signal.SIGTERM, raise_terminated)
    try:
        while pending:
            # Short waits: Ctrl-C reaches Python only between them.
            ready, pending = ray.wait(pending, num_returns=1, timeout=min(1.0, progress_every))
            for ref in ready:
                run = refs[ref]
                try:
                    ray.get(ref)
                    done += 1
                except ray.exceptions.RayError as error:
                    cause = getattr(error, "cause", None) or error
                    failures.append((run, str(cause).strip().splitlines()[-1] if str(cause).strip() else
                                     type(cause).__name__))
            if ready or not pending or time.time() - reported >= progress_every:
                reported = time.time()
                frames = frames_gained()
                hours = max(time.time() - started, 1e-9) / 3600
                running = sum(_started(refs[ref], started) for ref in pending)
                say(f"{grid.name}: {done} done, {running} running, {len(pending) - running} queued, "
                    f"{len(failures)} failed; {frames / hours:,.0f} frames/hour")
    finally:
        ray.shutdown()  # the training processes die with their workers; their checkpoints stay
        signal.signal(signal.SIGTERM, before)
    for run, message in failures:
        say(f"failed: {run.run_dir}: {message}")
    return failures
