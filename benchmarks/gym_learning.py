"""Methods side by side on the sparse Gym tasks with distractor dimensions: evaluation curves and final returns.

    python benchmarks/gym_learning.py       # DrQ-v2 and SRL, 2 tasks x Nm 1, 3 x 3 seeds: ~100 min on 2 cores
    python benchmarks/gym_learning.py --noise-dims 1 2 3 --cartpole-frames 50000 --pendulum-frames 100000
    python benchmarks/gym_learning.py --prefix fig12 --noise-dims 1 2 3 --seeds 5 --cartpole-frames 8000 \
        --pendulum-frames 12000 --spread std --extra backbone=sac batch_size=128 \
        --methods srl kemertas kemertas_nonorm:kemertas,kemertas.max_norm=false   # Figure 12 on SAC: ~2.5 h

A method is an agent name, or ``label:agent,key=value,...`` for a variant with its own overrides (its runs
go to an experiment of their own, ``<prefix>_<label>_nm<N>``).

The CPU-scale learning check of the suites issue: every (task, Nm, agent, seed) is one ``srl train`` run
from the task's preset, ``--workers`` at a time with one thread each. At the presets' widths (hidden_dim
1024, batch 512) one update takes ~170 ms on one core, so a 50k-frame cartpole run would take over an hour:
the check runs hidden_dim 256 and shorter budgets (``--cartpole-frames``, ``--pendulum-frames``) with the
noise schedule shortened to match, which is stated with the results. Runs that finished before are reused.
Evaluation is on the dense task, as in [KEM] (ambiguity 23). Writes ``<prefix>.png`` (one panel per task and Nm) in
``--runs-dir``.
"""

import argparse
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from objective_learning import plot_curves, run, summary

TASKS = {"gym/continuous_cartpole": "cartpole_frames", "gym/sparse_pendulum": "pendulum_frames"}


def parse_method(text):
    """``srl`` -> ("srl", ("srl", [])); ``nonorm:kemertas,kemertas.max_norm=false`` -> ("nonorm", ("kemertas",
    ["kemertas.max_norm=false"]))."""
    label, _, spec = text.partition(":")
    if not spec:
        return label, (label, [])
    agent, *overrides = spec.split(",")
    return label, (agent, overrides)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--methods", nargs="+", default=["drqv2", "srl"])
    parser.add_argument("--prefix", default="gym_learning", help="experiment names: <prefix>_nm<N>")
    parser.add_argument("--noise-dims", nargs="+", type=int, default=[1, 3])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--task-seeds", nargs="*", default=[], metavar="TASK=N",
                        help="fewer seeds for a task, e.g. gym/continuous_cartpole=3 (a comparison cut short)")
    parser.add_argument("--cartpole-frames", type=int, default=20_000)
    parser.add_argument("--pendulum-frames", type=int, default=30_000)
    parser.add_argument("--hidden-dim", type=int, default=256)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs-dir", default="runs")
    parser.add_argument("--extra", nargs="*", default=[], help="more key=value overrides for every run")
    parser.add_argument("--spread", default="seeds", choices=("seeds", "std"),
                        help="draw each seed faintly, or shade one standard deviation (the paper's Figure 12)")
    args = parser.parse_args()

    def setting(task, nm):
        frames = getattr(args, TASKS[task])
        # The presets decay the noise over 20% of the spec's budget; keep that at most a third of this one.
        decay = min({"gym/continuous_cartpole": 10_000, "gym/sparse_pendulum": 20_000}[task], frames // 3)
        return frames, [f"noise_dims={nm}", f"hidden_dim={args.hidden_dim}",
                        f"stddev_schedule=linear(1.0,0.1,{decay})", *args.extra]

    methods = dict(parse_method(m) for m in args.methods)  # label -> (agent, overrides)
    labels = list(methods)
    seeds = range(1, args.seeds + 1)
    task_seeds = {task: int(n) for task, _, n in (item.partition("=") for item in args.task_seeds)}
    # Seed by seed, so that a comparison stopped early (then rerun with fewer --seeds, reusing what finished)
    # has every setting; within a seed the longest runs first, so that the workers finish together.
    jobs = [(task, nm, label, seed) for seed in seeds for task in reversed(TASKS) for label in reversed(labels)
            for nm in args.noise_dims if seed <= task_seeds.get(task, args.seeds)]

    def one(job):
        task, nm, label, seed = job
        frames, overrides = setting(task, nm)
        agent, extra = methods[label]
        experiment = f"{args.prefix}_nm{nm}" if not extra else f"{args.prefix}_{label}_nm{nm}"
        return run(agent, seed, task, frames, args.runs_dir, experiment, [*overrides, *extra])

    with ThreadPoolExecutor(args.workers) as pool:
        outcomes = dict(zip(jobs, pool.map(one, jobs)))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(TASKS), len(args.noise_dims), figsize=(4.5 * len(args.noise_dims), 7),
                             squeeze=False)
    for row, task in enumerate(TASKS):
        for col, nm in enumerate(args.noise_dims):
            task_range = range(1, task_seeds.get(task, args.seeds) + 1)
            group = {(label, seed): outcomes[task, nm, label, seed] for label in labels for seed in task_range}
            results = {key: curve for key, (curve, _) in group.items()}
            frames, overrides = setting(task, nm)
            print(f"\n{task}, Nm = {nm}, {frames} frames, {len(task_range)} seeds, {' '.join(overrides)}")
            print(summary(results, group, labels, task_range))
            ax = axes[row][col]
            plot_curves(ax, results, labels, args.spread)
            ax.set_title(f"{task.split('/')[1]}, Nm = {nm}")
    fig.tight_layout()
    path = Path(args.runs_dir) / f"{args.prefix}.png"
    fig.savefig(path, dpi=110)
    print(f"curves: {path}")


if __name__ == "__main__":
    main()
