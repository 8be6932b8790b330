"""Learning curves like the paper's Figures 10 to 12: a panel per task, a line per method, the mean over seeds
with one standard deviation shaded, frames on the x-axis; on DeepMind Control tasks the published DrQ-v2
curves (``reference/drqv2``, MIT, from facebookresearch/drqv2) drawn in grey behind them.

A method's curve uses the evaluation frames that all of its seeds reached, so an unfinished seed shortens
its method's line instead of bending the mean; the legend says how many seeds each line averages.
"""

import csv
import gzip
from pathlib import Path

import numpy as np

from srl.errors import UserError

REFERENCE = Path(__file__).parent / "reference" / "drqv2"


def _mean_over(curves):
    """(frames, mean, std, seeds) of {frame: value} curves at the frames every one of them has, or None."""
    curves = [c for c in curves if c]
    if not curves:
        return None
    frames = sorted(set.intersection(*(set(c) for c in curves)))
    values = np.array([[c[f] for f in frames] for c in curves], dtype=float)
    return np.array(frames), values.mean(0), values.std(0), len(curves)


def mean_curve(runs, column):
    """(frames, mean, std, seeds) over ``runs`` at the evaluation frames every one of them has."""
    return _mean_over([dict(zip(*run.curve(column))) for run in runs])


def reference_curve(task):
    """The published DrQ-v2 curve of a ``dmc/...`` task as (frames, mean, std, seeds), or None."""
    suite, _, name = task.partition("/")
    path = REFERENCE / f"dmc_{name}.csv.gz"
    if suite != "dmc" or not path.is_file():
        return None
    by_seed = {}
    with gzip.open(path, "rt", newline="") as f:
        for row in csv.DictReader(f):
            by_seed.setdefault(row["seed"], {})[int(row["frame"])] = float(row["episode_reward"])
    return _mean_over(list(by_seed.values()))


def plot(runs, path, metric="reward", reference=True, columns=4):
    """Writes the figure to ``path`` and returns the tasks it drew, in panel order."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({run.task for run in runs})
    methods = sorted({run.method for run in runs})
    colors = {m: f"C{i % 10}" for i, m in enumerate(methods)}
    columns = min(columns, len(tasks))
    rows = -(-len(tasks) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.3 * rows), squeeze=False)
    drawn = []
    for ax, task in zip(axes.flat, tasks):
        if metric == "reward" and reference and (published := reference_curve(task)) is not None:
            frames, mean, std, seeds = published
            limit = max(run.evals[-1]["frame"] for run in runs if run.task == task and run.evals)
            keep = frames <= limit  # the published million frames would flatten a short run's curve
            keep[:2] = True
            ax.plot(frames[keep], mean[keep], color="0.5", linestyle="--", label=f"DrQ-v2, published ({seeds} seeds)")
            ax.fill_between(frames[keep], (mean - std)[keep], (mean + std)[keep], color="0.5", alpha=0.15)
        for method in methods:
            group = [run for run in runs if run.task == task and run.method == method]
            column = "episode_reward" if metric == "reward" else (group[0].success_column() if group else None)
            curve = mean_curve(group, column) if column else None
            if curve is None:
                continue
            frames, mean, std, seeds = curve
            ax.plot(frames, mean, color=colors[method], label=f"{method} ({seeds} seed{'s' * (seeds > 1)})")
            ax.fill_between(frames, mean - std, mean + std, color=colors[method], alpha=0.2)
        if ax.lines:
            drawn.append(task)
        ax.set_title(task)
        ax.set_xlabel("frames")
        ax.set_ylabel("evaluation return" if metric == "reward" else "evaluation success rate")
        ax.legend(fontsize="small")
    for ax in axes.flat[len(tasks):]:
        ax.axis("off")
    if not drawn:
        plt.close(fig)
        raise UserError(f"no run under this directory has a {metric} curve to plot"
                        + (" (success exists on the metaworld and adroit suites only)" if metric == "success" else ""))
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return drawn
