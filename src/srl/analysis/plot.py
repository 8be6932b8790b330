"""Learning curves like the paper's Figures 10 to 12: a panel per task, a line per method, the mean over seeds
with one standard deviation shaded, frames on the x-axis; on DeepMind Control tasks the published DrQ-v2
curves (``reference/drqv2``, MIT, from facebookresearch/drqv2) drawn in grey behind them.

A method's curve uses the evaluation frames that all of its seeds reached, so an unfinished seed shortens
its method's line instead of bending the mean; the legend says how many seeds each line averages. An evaluation
is drawn at the point of the schedule it answers (the multiple of ``eval_every_frames`` it is the first episode
boundary past, or the budget for the last): on tasks whose episodes end early (the Gym cartpole) each seed
evaluates a few frames past that point, at frames no other seed shares.
"""

import csv
import gzip
import math
import os
from pathlib import Path

import numpy as np

from srl.analysis.runs import read_evals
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


def scheduled(run, frame):
    """The point of the evaluation schedule that an evaluation at ``frame`` answers: evaluations happen at the
    first episode boundary past each multiple of ``eval_every_frames``, and at the budget's end."""
    every = run.config.get("eval_every_frames")
    if frame >= run.num_train_frames:
        return run.num_train_frames
    return int(frame // every * every) if every else frame


def scheduled_curve(run, column):
    """{schedule point: value} of one run, the first evaluation answering each point: a run extended past its
    old budget keeps that budget's evaluation, which answers a point an earlier one already did."""
    curve = {}
    for frame, value in zip(*run.curve(column)):
        curve.setdefault(scheduled(run, frame), value)
    return curve


def mean_curve(runs, column):
    """(frames, mean, std, seeds) over ``runs`` at the evaluation points every one of them has."""
    return _mean_over([scheduled_curve(run, column) for run in runs])


def read_train(run):
    """train.csv's rows as floats (an episode's end each: its return, the latest update's diagnostics), or []."""
    path = Path(run.path) / "train.csv"
    return read_evals(path) if path.is_file() else []


def train_curve(rows, column, width):
    """{bin end: mean of ``column`` over the rows in that bin} of one run's train.csv rows, bins of ``width``
    frames ending at width, 2 width, ...: on tasks whose episodes end early every seed logs at its own frames,
    so only bins line them up. Rows without the column (before the first update) are left out."""
    bins = {}
    for row in rows:
        value = row.get(column, math.nan)
        if not math.isnan(value):
            bins.setdefault(int(-(-row["frame"] // width) * width), []).append(value)
    return {end: float(np.mean(values)) for end, values in sorted(bins.items())}


def train_width(runs, width=None):
    """The bins' width: ``width`` if given, else a twentieth of the longest budget (at least one frame)."""
    if width is not None:
        if width < 1:
            raise UserError("--bin must be at least 1 frame")
        return int(width)
    return max(1, max(run.num_train_frames for run in runs) // 20)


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


def _panels(runs, split):
    """{(task, value): runs} in panel order; ``value`` is None unless ``split`` names a config key."""
    panels = {}
    for run in runs:
        panels.setdefault((run.task, run.setting(split) if split else None), []).append(run)
    return dict(sorted(panels.items(), key=lambda item: (item[0][0], str(item[0][1]))))


def _line_labels(methods):
    """The methods of one panel less the folders and labels they all begin with: ``nm1_srl/srl_sac`` and
    ``nm1_kemertas/kemertas_sac`` are drawn as ``srl/srl_sac`` and ``kemertas/kemertas_sac``."""
    if len(methods) < 2:
        return {m: m for m in methods}
    common = len(os.path.commonprefix(methods))
    cut = max((i + 1 for i, c in enumerate(methods[0][:common]) if c in "_/"), default=0)
    return {m: m[cut:] or m for m in methods}


def line_styles(panels, split=None):
    """{panel: {method: (label, colour)}}, a method keeping its colour from panel to panel. Where the variant
    folders name the split setting (Figure 12's ``noise_dims1_kemertas``, ``cartpole_noise_dims2_kemertas``), a
    line is its folder less that setting's label and what precedes it, and is coloured by that; otherwise by its
    folder, labelled without the folders every line of its panel shares."""
    named = {}
    for (task, value), members in panels.items():
        methods = sorted({run.method for run in members})
        token = f"{split}{value}_"
        if split and all(token in method.split("/")[0] for method in methods):
            named[(task, value)] = {m: (m.split(token, 1)[1],) * 2 for m in methods}
        else:
            named[(task, value)] = {m: (label, m) for m, label in _line_labels(methods).items()}
    keys = sorted({key for lines in named.values() for _, key in lines.values()})
    if len(keys) <= 10:
        palette = [f"C{i}" for i in range(10)]
    else:  # a readings screen draws 19 lines: tab20's pairs, so no two lines of a panel share a colour
        from matplotlib import colormaps
        from matplotlib.colors import to_hex

        palette = [to_hex(c) for c in colormaps["tab20"].colors]
    return {panel: {m: (label, palette[keys.index(key) % len(palette)]) for m, (label, key) in lines.items()}
            for panel, lines in named.items()}


def draw_mean(ax, runs, column, label, color, seeds=False, linewidth=None):
    """One line: the mean of ``column`` over ``runs`` at the points they share, with each seed's curve faintly
    (``seeds``) or one standard deviation shaded; nothing where no run has that column."""
    curve = mean_curve(runs, column)
    if curve is None:
        return
    frames, mean, std, count = curve
    ax.plot(frames, mean, color=color, linewidth=linewidth, label=f"{label} ({count} seed{'s' * (count > 1)})")
    if seeds:
        for run in runs:
            points = sorted(scheduled_curve(run, column).items())
            ax.plot(*zip(*points), color=color, alpha=0.25, linewidth=0.8)
    else:
        ax.fill_between(frames, mean - std, mean + std, color=color, alpha=0.2)


def draw_train(ax, runs, column, width, label, color, seeds=False):
    """One line of a training diagnostic: its bins' mean over ``runs`` at the bins they share, each seed's
    curve faintly (``seeds``) or one standard deviation shaded; nothing where no run logs that column."""
    curves = [train_curve(read_train(run), column, width) for run in runs]
    curve = _mean_over(curves)
    if curve is None or not len(curve[0]):
        return
    frames, mean, std, count = curve
    ax.plot(frames, mean, color=color, label=f"{label} ({count} seed{'s' * (count > 1)})")
    if seeds:
        for points in filter(None, curves):
            ax.plot(list(points), list(points.values()), color=color, alpha=0.25, linewidth=0.8)
    else:
        ax.fill_between(frames, mean - std, mean + std, color=color, alpha=0.2)


def plot(runs, path, metric="reward", reference=True, columns=4, split=None, seeds=False, train=None,
         width=None):
    """Writes the figure to ``path`` and returns its panels' titles, in order: a panel per task, or with ``split``
    (a config key such as ``noise_dims``) per task and value of that key, as Figure 12 lays out its distractor
    settings. ``seeds``: draw each seed's curve faintly instead of shading one standard deviation. ``train``: a
    column of train.csv (a loss, a coefficient such as ``revbis_c_next``) instead of the evaluation return, the
    mean of each run's rows in bins of ``width`` frames (default a twentieth of the budget)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = _panels(runs, split)
    styles = line_styles(panels, split)
    width = train_width(runs, width) if train else None
    columns = min(columns, len(panels))
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.3 * rows), squeeze=False)
    drawn = []
    for ax, ((task, value), members) in zip(axes.flat, panels.items()):
        title = task if split is None else f"{task}, {split}={value}"
        if not train and metric == "reward" and reference and (published := reference_curve(task)) is not None:
            frames, mean, std, count = published
            limit = max(run.evals[-1]["frame"] for run in members if run.evals)
            keep = frames <= limit  # the published million frames would flatten a short run's curve
            keep[:2] = True
            ax.plot(frames[keep], mean[keep], color="0.5", linestyle="--", label=f"DrQ-v2, published ({count} seeds)")
            ax.fill_between(frames[keep], (mean - std)[keep], (mean + std)[keep], color="0.5", alpha=0.15)
        here = sorted(styles[(task, value)])
        for method in here:
            group = [run for run in members if run.method == method]
            column = "episode_reward" if metric == "reward" else group[0].success_column()
            label, color = styles[(task, value)][method]
            if train:
                draw_train(ax, group, train, width, label, color, seeds)
            elif column:
                draw_mean(ax, group, column, label, color, seeds)
        if ax.lines:
            drawn.append(title)
        ax.set_title(title, fontsize="medium")
        ax.set_xlabel(f"frames (train.csv, bins of {width})" if train else "frames")
        ax.set_ylabel(train if train else "evaluation return" if metric == "reward" else "evaluation success rate")
        if ax.lines:
            ax.legend(fontsize="small")
    for ax in axes.flat[len(panels):]:
        ax.axis("off")
    if not drawn and train:
        plt.close(fig)
        logged = sorted({key for run in runs for key in (read_train(run)[:1] or [{}])[0]} - {"frame"})
        raise UserError(f"no run under this directory logs {train!r} in its train.csv: name one of its columns"
                        + (f" ({', '.join(logged)})" if logged else ""))
    if not drawn:
        plt.close(fig)
        raise UserError(f"no run under this directory has a {metric} curve to plot"
                        + (" (success exists on the metaworld and adroit suites only)" if metric == "success" else ""))
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return drawn
