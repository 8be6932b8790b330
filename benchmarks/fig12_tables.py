"""Figure 12's per-seed rows and the page's tables (docs/experiments/fig12.md).

    python benchmarks/fig12_tables.py rows runs/fig12_cpu benchmarks/results/fig12_cpu_seed1.csv --seed 1 \
        --keep benchmarks/results/fig12_cpu_runs
    python benchmarks/fig12_tables.py table benchmarks/results/fig12_cpu_seed*.csv
    srl plot benchmarks/results/fig12_cpu_runs --split noise_dims     # the curves of every kept seed

``rows``: a CSV row per run of a Figure 12 grid (its cell: task, N_m and the grid's method label; its seed; its
final and best evaluation return; the frames it reached), the rows a slice commits so that a later session adds
to them (``runs/`` is not kept); with ``--keep DIR`` each run's config.yaml and eval.csv, the two files
``srl plot``, ``srl table`` and ``srl stats`` read, are copied under DIR at the same relative path. ``table``:
per cell, the mean, the IQM and the 95% stratified-bootstrap interval of each over seeds (rliable, as
``srl stats``, on the returns of 0 to 200), then each reading's comparison: the difference of mean final returns,
SRL as their update steps it minus their method, with its 95% bootstrap interval, and whether it separates them
(the interval excludes 0).
"""

from pathlib import Path

import numpy as np

from srl.analysis.seed_rows import command_line, final_rows, read_cells, write_rows as write_csv
from srl.analysis.stats import aggregate, difference_interval

FIELDS = ["task", "noise_dims", "method", "seed", "final_return", "best_return", "frames", "num_train_frames"]
METHODS = {"srl_theirs": "SRL, their update", "srl_theirs_ir_id": "SRL, their update + IR + ID",
           "kemertas": "Kemertas et al. (norm + IR + ID)", "kemertas_norm_only": "Kemertas et al. (norm only)",
           "kemertas_nonorm": "IR + ID, no norm", "dbc_theirs": "neither (DBC on their SAC)",
           "srl": "SRL at its defaults"}
# Each reading of "SRL inserted into their framework" (docs/decisions.md#d44): SRL's cell against their method's,
# and against their objective without the norm (the paper's SRL has none either).
READINGS = {"with their IR + ID": ("srl_theirs_ir_id", "kemertas"), "bare": ("srl_theirs", "kemertas_norm_only"),
            "with IR + ID, against theirs without the norm": ("srl_theirs_ir_id", "kemertas_nonorm"),
            "bare, against DBC on their SAC": ("srl_theirs", "dbc_theirs")}
MIN_SEEDS = 3  # fewer seeds a side make no interval worth the name: said, not judged
SCALE = 200.0  # the gym tasks' returns lie in [0, 200]: rliable's scores are return / 200


def method_label(run):
    """The grid's method label: the last part of the variant folder (``cartpole_noise_dims1_kemertas_nonorm``)."""
    variant = run.method.split("/")[0]
    _, sep, rest = variant.partition(f"noise_dims{run.config['noise_dims']}_")
    return rest if sep else run.method


def write_rows(runs_dir, out, seeds=None, keep=None):
    rows = [{**row, "noise_dims": run.config["noise_dims"], "method": method_label(run)}
            for run, row in final_rows(runs_dir, seeds, keep=keep)]
    return write_csv(out, FIELDS, rows)


def read_rows(paths):
    """{(task, N_m, budget frames, method): {seed: final return}} over the CSVs given; a seed found twice is refused."""
    return read_cells(paths, lambda r: (r["task"], int(r["noise_dims"]), int(r["num_train_frames"]), r["method"]),
                      lambda r: float(r["final_return"]))


def table(paths, reps=2000, seed=0):
    cells = read_rows(paths)
    matrices = {cell: np.array([[v / SCALE] for _, v in sorted(seeds.items())]) for cell, seeds in cells.items()}
    points, intervals = aggregate(matrices, reps=reps, seed=seed)  # IQM, median, mean, optimality gap
    lines = ["Final evaluation return (of 200) over seeds: the mean and the IQM, each with its 95% "
             f"stratified-bootstrap interval (rliable, {reps} resamples), and each seed's value.", "",
             "| task | N_m | frames | method | seeds | mean [95% CI] | IQM [95% CI] | per seed |", "|---" * 8 + "|"]

    def interval(cell, k):
        return (f"{SCALE * points[cell][k]:.1f} [{SCALE * intervals[cell][0][k]:.1f}, "
                f"{SCALE * intervals[cell][1][k]:.1f}]")

    order = list(METHODS)
    for cell in sorted(cells, key=lambda c: (c[0], c[1], c[2], order.index(c[3]) if c[3] in order else 99)):
        task, n, frames, method = cell
        values = " ".join(f"{v:.0f}" for _, v in sorted(cells[cell].items()))
        lines.append(f"| `{task}` | {n} | {frames // 1000}k | {METHODS.get(method, method)} | {len(cells[cell])} | "
                     f"{interval(cell, 2)} | {interval(cell, 0)} | {values} |")
    lines += ["", "Each reading: SRL as their update steps it minus their method, the difference of mean final "
              "returns with its 95% bootstrap interval; separated only where the interval excludes 0 (and both have "
              f"at least {MIN_SEEDS} seeds).", "",
              "| task | N_m | frames | reading | SRL - theirs [95% CI] | separated? |", "|---" * 6 + "|"]
    for task, n, frames in sorted({c[:3] for c in cells}):
        for reading, (ours, theirs) in READINGS.items():
            a, b = cells.get((task, n, frames, ours)), cells.get((task, n, frames, theirs))
            if not a or not b:
                continue
            diff, low, high = difference_interval(list(a.values()), list(b.values()), reps, seed)
            verdict = "SRL ahead" if low > 0 else "theirs ahead" if high < 0 else "no"
            if min(len(a), len(b)) < MIN_SEEDS:
                verdict = f"too few seeds ({min(len(a), len(b))})"
            lines.append(f"| `{task}` | {n} | {frames // 1000}k | {reading} | {diff:+.1f} [{low:+.1f}, {high:+.1f}] | "
                         f"{verdict} |")
    return "\n".join(lines) + "\n"


def main():
    parser, _, _ = command_line(__doc__.splitlines()[0])
    args = parser.parse_args()
    if args.command == "rows":
        written = write_rows(Path(args.runs_dir), args.out, set(args.seed or ()), args.keep)
        print(f"{len(written)} rows to {args.out}")
    else:
        print(table([Path(p) for p in args.csv], args.reps), end="")


if __name__ == "__main__":
    main()
