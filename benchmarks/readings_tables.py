"""The SRL-readings screen's per-seed rows and the page's table (docs/experiments/srl-readings.md).

    srl sweep experiment=srl_readings --only seed=1
    srl probe runs/srl_readings/*/dmc/cartpole_swingup/*/seed1 --out benchmarks/results/srl_readings_probe_seed1
    python benchmarks/readings_tables.py rows runs/srl_readings benchmarks/results/srl_readings_seed1.csv --seed 1 \
        --keep benchmarks/results/srl_readings_runs
    python benchmarks/readings_tables.py table benchmarks/results/srl_readings_seed*.csv \
        --probe benchmarks/results/srl_readings_probe_seed*/probe.json

``rows``: a CSV row per run of a readings grid (its reading: the grid's label, the run's ``experiment``; task,
seed, final and best evaluation return, the frames it reached, and its time per update: the seconds its
train.csv spent updating over the updates made, compilation and all), the rows a slice commits (``runs/`` is not
kept); ``--keep DIR`` copies each run's config.yaml and eval.csv under DIR, for ``srl plot`` and ``srl stats``.

``table``: per task and budget, a row per reading: the mean and the IQM of the final return over seeds, each with
its 95% stratified-bootstrap interval (rliable, as ``srl stats``, on the suite's [0, 1] score), each seed's value,
milliseconds per update, and, given ``--probe``, the mean over seeds of the latent's probe figures (spread,
effective rank, value alignment, task R^2: ``docs/probes.md``). Then each reading against the backbone alone and
against SRL's default: the difference of mean final returns with its 95% bootstrap interval, and whether the
issue's follow-up rule picks it (its mean inside the backbone's interval, or above the default's by more than its
own spread over seeds).
"""

import argparse
import csv
from pathlib import Path

import numpy as np

from srl.analysis.runs import find_runs, keep_files
from srl.analysis.speed import speed
from srl.analysis.stats import SCORES, aggregate, difference_interval

FIELDS = ["task", "reading", "agent", "seed", "final_return", "best_return", "frames", "num_train_frames",
          "updates", "ms_per_update"]
BACKBONE, DEFAULT = "drqv2", "default"  # the grid's labels of DrQ-v2 alone and of SRL at its defaults
PROBED = [("spread", "spread"), ("effective_rank", "eff. rank"), ("value_alignment", "value align."),
          ("task_r2", "task R^2")]
MIN_SEEDS = 3  # fewer seeds a side make no interval worth the name: said, not judged


def reading_of(run):
    """The grid's label of a run: its ``experiment`` (a readings grid names each reading so), else its method."""
    return str(run.config.get("experiment") or run.method.split("/")[0])


def update_time(run):
    """(updates, milliseconds per update) from the run's train.csv; (0, nan) for a run that has none yet."""
    train_csv = run.path / "train.csv"
    if not train_csv.is_file():
        return 0, float("nan")
    with open(train_csv, newline="") as f:
        last = None
        for last in csv.DictReader(f):
            pass
    updates = int(float(last["update"])) if last else 0
    seconds = speed(train_csv)["update_s"]
    return updates, (1000.0 * seconds / updates if updates else float("nan"))


def write_rows(runs_dir, out, seeds=None, keep=None):
    rows = []
    for run in find_runs(runs_dir):
        if seeds and run.seed not in seeds:
            continue
        frames, returns = run.curve("episode_reward")
        if not returns:
            continue
        if keep:
            keep_files(run, runs_dir, keep)
        updates, ms = update_time(run)
        rows.append({"task": run.task, "reading": reading_of(run), "agent": run.config["agent"]["name"],
                     "seed": run.seed, "final_return": returns[-1], "best_return": max(returns),
                     "frames": int(frames[-1]), "num_train_frames": run.num_train_frames, "updates": updates,
                     "ms_per_update": f"{ms:.3f}"})
    with open(out, "w", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    return rows


def read_rows(paths):
    """{(task, budget frames, reading): {seed: (final return, ms per update)}}, finished runs only; a seed found
    twice is refused."""
    cells = {}
    for path in paths:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                if int(row["frames"]) < int(row["num_train_frames"]):
                    continue  # an unfinished run is no final return
                cell = (row["task"], int(row["num_train_frames"]), row["reading"])
                seeds = cells.setdefault(cell, {})
                seed = int(row["seed"])
                if seed in seeds:
                    raise SystemExit(f"{path}: {cell} seed {seed} appears twice: pass each slice once")
                seeds[seed] = (float(row["final_return"]), float(row["ms_per_update"]))
    return cells


def probe_means(paths):
    """{(task, reading): {metric: mean over seeds}} of the latent's figures at each run's latest probed frame."""
    from srl.probe import run as probe

    rows = probe.final_rows([row for path in paths for row in probe.read_rows(path)])
    by_cell = {}
    for r in rows:
        by_cell.setdefault((r.task, r.method.split("/")[0]), []).append(r.figures["latent"])
    return {cell: {metric: float(np.mean([f[metric] for f in figures if f.get(metric) is not None] or [np.nan]))
                   for metric, _ in PROBED} for cell, figures in by_cell.items()}


def in_order(cells, task, frames):
    """One task's cells: DrQ-v2 alone, SRL's default, then the readings by name."""
    return sorted((c for c in cells if c[:2] == (task, frames)), key=lambda c: (c[2] != BACKBONE, c[2] != DEFAULT, c[2]))


def table(paths, probe_paths=(), reps=2000, seed=0):
    cells = read_rows(paths)
    probed = probe_means(probe_paths) if probe_paths else {}
    scale = {cell: SCORES[cell[0].partition("/")[0]][1] for cell in cells}
    matrices = {cell: np.array([[r / scale[cell]] for r, _ in seeds.values()]) for cell, seeds in cells.items()}
    points, intervals = aggregate(matrices, reps=reps, seed=seed)  # IQM, median, mean, optimality gap

    def interval(cell, k):
        s = scale[cell]
        return f"{s * points[cell][k]:.0f} [{s * intervals[cell][0][k]:.0f}, {s * intervals[cell][1][k]:.0f}]"

    lines = [f"Final evaluation return over seeds: the mean and the IQM, each with its 95% stratified-bootstrap "
             f"interval (rliable, {reps} resamples), each seed's value, and milliseconds per update (mean over seeds)"
             + ("; the latent's probe figures, mean over seeds." if probed else "."), ""]
    head = ["task", "frames", "reading", "seeds", "mean [95% CI]", "IQM [95% CI]", "per seed", "ms/update"]
    head += [name for _, name in PROBED] if probed else []
    lines += ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    groups = sorted({cell[:2] for cell in cells})
    for task, frames in groups:
        for cell in in_order(cells, task, frames):
            seeds = cells[cell]
            values = " ".join(f"{r:.0f}" for _, (r, _) in sorted(seeds.items()))
            ms = np.nanmean([m for _, m in seeds.values()]) if any(np.isfinite(m) for _, m in seeds.values()) else None
            row = [f"`{task}`", f"{frames // 1000}k", cell[2], str(len(seeds)), interval(cell, 2), interval(cell, 0),
                   values, "-" if ms is None else f"{ms:.1f}"]
            if probed:
                figures = probed.get((task, cell[2]), {})
                row += ["-" if not np.isfinite(figures.get(metric, np.nan)) else
                        f"{figures[metric]:.1f}" if metric == "effective_rank" else f"{figures[metric]:.2f}"
                        for metric, _ in PROBED]
            lines.append("| " + " | ".join(row) + " |")
    lines += ["", "Each reading against DrQ-v2 alone and against SRL's default: the difference of mean final returns "
              "with its 95% bootstrap interval (separated only where it excludes 0, with at least "
              f"{MIN_SEEDS} seeds a side), and the follow-up rule: the reading's mean inside DrQ-v2's interval, or "
              "above the default's mean by more than its own spread (std over seeds).", "",
              "| task | frames | reading | - DrQ-v2 [95% CI] | - default [95% CI] | follow up? |", "|---" * 6 + "|"]
    for task, frames in groups:
        backbone, default = cells.get((task, frames, BACKBONE)), cells.get((task, frames, DEFAULT))
        for cell in in_order(cells, task, frames)[1 if backbone else 0:]:
            ours = [r for r, _ in cells[cell].values()]
            row = [f"`{task}`", f"{frames // 1000}k", cell[2]]
            for other in (backbone, default):
                if not other or other is cells[cell]:
                    row.append("-")
                    continue
                theirs = [r for r, _ in other.values()]
                diff, low, high = difference_interval(ours, theirs, reps, seed)
                verdict = ("ahead" if low > 0 else "behind" if high < 0 else "not separated")
                if min(len(ours), len(theirs)) < MIN_SEEDS:
                    verdict = f"too few seeds ({min(len(ours), len(theirs))})"
                row.append(f"{diff:+.0f} [{low:+.0f}, {high:+.0f}], {verdict}")
            picked = []
            if backbone:
                low, high = scale[cell] * intervals[(task, frames, BACKBONE)][:, 2]
                if low <= np.mean(ours) <= high:
                    picked.append("inside DrQ-v2's interval")
            if default and cell[2] != DEFAULT:
                if np.mean(ours) - np.mean([r for r, _ in default.values()]) > np.std(ours):
                    picked.append("above the default by more than its spread")
            row.append("yes: " + "; ".join(picked) if picked else "no")
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rows = sub.add_parser("rows")
    rows.add_argument("runs_dir")
    rows.add_argument("out")
    rows.add_argument("--seed", type=int, action="append", help="only this seed (repeatable)")
    rows.add_argument("--keep", help="copy each run's config.yaml and eval.csv under this folder too")
    tables = sub.add_parser("table")
    tables.add_argument("csv", nargs="+")
    tables.add_argument("--probe", nargs="+", default=(), help="probe.json files that srl probe wrote")
    tables.add_argument("--reps", type=int, default=2000)
    args = parser.parse_args()
    if args.command == "rows":
        written = write_rows(Path(args.runs_dir), args.out, set(args.seed or ()), args.keep)
        print(f"{len(written)} rows to {args.out}")
    else:
        print(table([Path(p) for p in args.csv], [Path(p) for p in args.probe], args.reps), end="")


if __name__ == "__main__":
    main()
