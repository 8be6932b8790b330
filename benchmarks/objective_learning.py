"""SRL, DBC and DrQ-v2 side by side from states on a sparse task: evaluation curves and final returns.

    python benchmarks/objective_learning.py                        # 3 seeds x 3 agents, ~1 h on 2 cores
    python benchmarks/objective_learning.py --frames 30000 --seeds 1 --agents srl drqv2

Runs ``srl train`` once per (agent, seed), ``--workers`` at a time with one thread each (2 workers on a
2-core machine), in the quickstart's setting (states, hidden_dim 256, a 25k-frame exploration schedule) on
``--task``; runs that finished before are reused, so an interrupted comparison picks up where it stopped.
Prints each run's curve, then per agent the mean and spread of the final and the best evaluation return,
and writes ``curves.png`` (mean and per-seed curves) next to the runs.
"""

import argparse
import csv
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

_HYDRA = threading.Lock()
SETTING = ["obs=states", "frame_stack=1", "hidden_dim=256", "eval_every_frames=10000", "num_eval_episodes=5",
           "stddev_schedule=linear(1.0,0.1,25000)"]


def run(agent, seed, task, frames, runs_dir, experiment, setting, quiet=False):
    """One ``srl train`` run in a child process with one thread; returns its eval curve and rewarded frames."""
    overrides = [f"agent={agent}", f"task={task}", f"seed={seed}", f"num_train_frames={frames}",
                 f"runs_dir={runs_dir}", f"experiment={experiment}", *setting]
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    started = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "srl.cli", "train", *overrides, "--quiet"], env=env,
                            capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"{agent} seed {seed} failed: {result.stderr.strip().splitlines()[-1:]}")
    from srl.config import load_config
    from srl.train.trainer import run_directory

    with _HYDRA:  # Hydra's global state serves one composition at a time
        run_dir = run_directory(load_config(overrides))  # <agent>_sac on the SAC backbone
    with open(run_dir / "eval.csv", newline="") as f:
        curve = [(int(r["frame"]), float(r["episode_reward"])) for r in csv.DictReader(f)]
    with open(run_dir / "train.csv", newline="") as f:
        rewarded = [int(r["frame"]) for r in csv.DictReader(f) if float(r["episode_reward"]) > 0]
    if not quiet:
        print(f"{experiment} {task} {agent} seed {seed}: "
              + "  ".join(f"{frame // 1000}k:{ret:.0f}" for frame, ret in curve)
              + f"   ({time.perf_counter() - started:.0f} s)", flush=True)
    return curve, rewarded


def plot_curves(ax, results, agents, spread="seeds"):
    """Mean (bold) evaluation curves of ``results[(agent, seed)]`` on one axis, with each seed's curve faint
    (``spread="seeds"``) or one standard deviation over seeds shaded (``"std"``, the paper's Figure 12)."""
    import numpy as np

    for color, agent in zip(("C0", "C1", "C2", "C3"), agents):
        curves = [results[key] for key in results if key[0] == agent]
        length = min(len(c) for c in curves)
        frames = np.array([f for f, _ in curves[0][:length]])
        returns = np.array([[r for _, r in c[:length]] for c in curves])
        mean = returns.mean(0)
        if spread == "std":
            ax.fill_between(frames, mean - returns.std(0), mean + returns.std(0), color=color, alpha=0.2)
        else:
            for row in returns:
                ax.plot(frames, row, color=color, alpha=0.25, linewidth=0.8)
        ax.plot(frames, mean, color=color, label=f"{agent} ({len(curves)} seeds)")
    ax.set_xlabel("frames")
    ax.set_ylabel("evaluation return")
    ax.legend()


def plot(results, agents, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    plot_curves(ax, results, agents)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def summary(results, outcomes, agents, seeds):
    """Per agent: final and best evaluation return (mean, per seed), and when training first found reward."""
    # On a sparse task the eval return can stay 0 for every agent; how often training episodes found any
    # reward at all, and how early, tells exploration apart.
    width = max(8, *(len(agent) + 1 for agent in agents))
    lines = [f"{'agent':<{width}}{'final mean':>11}{'final per seed':>18}{'best mean':>10}{'best per seed':>18}"
             f"{'rewarded train episodes':>25}{'first at frame':>22}"]
    for agent in agents:
        finals = [results[agent, s][-1][1] for s in seeds]
        bests = [max(r for _, r in results[agent, s]) for s in seeds]
        rewarded = [len(outcomes[agent, s][1]) for s in seeds]
        first = [str(outcomes[agent, s][1][0]) if outcomes[agent, s][1] else "-" for s in seeds]
        lines.append(f"{agent:<{width}}{sum(finals) / len(finals):>11.1f}{' '.join(f'{v:.0f}' for v in finals):>18}"
                     f"{sum(bests) / len(bests):>10.1f}{' '.join(f'{v:.0f}' for v in bests):>18}"
                     f"{' '.join(map(str, rewarded)):>25}{' '.join(first):>22}")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="dmc/cartpole_swingup_sparse")
    parser.add_argument("--agents", nargs="+", default=["drqv2", "srl", "dbc"])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--frames", type=int, default=100_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs-dir", default="runs")
    parser.add_argument("--extra", nargs="*", default=[], help="more key=value overrides for every run")
    args = parser.parse_args()

    jobs = [(agent, seed) for seed in range(1, args.seeds + 1) for agent in args.agents]
    setting = [*SETTING, *args.extra]
    with ThreadPoolExecutor(args.workers) as pool:
        outcomes = dict(zip(jobs, pool.map(
            lambda job: run(*job, args.task, args.frames, args.runs_dir, "objective_learning", setting), jobs)))
    results = {job: curve for job, (curve, _) in outcomes.items()}

    print(f"\n{args.task} from states, {args.frames} frames, {args.seeds} seeds")
    print(summary(results, outcomes, args.agents, range(1, args.seeds + 1)))
    path = Path(args.runs_dir) / "objective_learning" / args.task / "curves.png"
    plot(results, args.agents, path)
    print(f"curves: {path}")


if __name__ == "__main__":
    main()
