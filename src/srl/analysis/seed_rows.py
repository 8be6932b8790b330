"""Per-seed rows: a CSV row per run that a slice of a grid commits to ``benchmarks/results`` (``runs/`` is not kept
between sessions), and the cells a page's table reads back from those CSVs. The page scripts
(``benchmarks/fig12_tables.py``, ``benchmarks/readings_tables.py``) add their own columns and cells."""

import argparse
import csv

from srl.analysis.runs import find_runs, keep_files


def final_rows(runs_dir, seeds=None, tasks=None, keep=None):
    """(run, its row) for each run under ``runs_dir`` with an evaluation (of the seeds and tasks given): its final
    and best evaluation return, the frames it reached and its budget. ``keep``: copy the run's config.yaml and
    eval.csv there too."""
    for run in find_runs(runs_dir):
        if (seeds and run.seed not in seeds) or (tasks and run.task not in tasks):
            continue
        frames, returns = run.curve("episode_reward")
        if not returns:
            continue
        if keep:
            keep_files(run, runs_dir, keep)
        yield run, {"task": run.task, "seed": run.seed, "final_return": returns[-1], "best_return": max(returns),
                    "frames": int(frames[-1]), "num_train_frames": run.num_train_frames}


def write_rows(out, fields, rows):
    with open(out, "w", newline="") as f:
        writer = csv.DictWriter(f, fields)
        writer.writeheader()
        writer.writerows(rows)
    return rows


def read_cells(paths, cell_of, value_of):
    """{cell_of(row): {seed: value_of(row)}} over the finished runs' rows of the CSVs given (an unfinished run has no
    final return); a seed found twice in a cell is refused, so a slice passed twice cannot double its weight."""
    cells = {}
    for path in paths:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                if int(row["frames"]) < int(row["num_train_frames"]):
                    continue
                cell, seed = cell_of(row), int(row["seed"])
                seeds = cells.setdefault(cell, {})
                if seed in seeds:
                    raise SystemExit(f"{path}: {cell} seed {seed} appears twice: pass each slice once")
                seeds[seed] = value_of(row)
    return cells


def command_line(description):
    """(parser, rows, table): the page scripts' two commands with the options they share, for each script to add
    its own. ``rows RUNS_DIR OUT [--seed K] [--keep DIR]`` writes a slice's rows; ``table CSV... [--reps N]``."""
    parser = argparse.ArgumentParser(description=description)
    sub = parser.add_subparsers(dest="command", required=True)
    rows = sub.add_parser("rows")
    rows.add_argument("runs_dir")
    rows.add_argument("out")
    rows.add_argument("--seed", type=int, action="append", help="only this seed (repeatable)")
    rows.add_argument("--keep", help="copy each run's config.yaml and eval.csv under this folder too")
    table = sub.add_parser("table")
    table.add_argument("csv", nargs="+")
    table.add_argument("--reps", type=int, default=2000)
    parser.commands = sub  # for a script's commands of its own
    return parser, rows, table
