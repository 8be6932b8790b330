"""Figure 12's per-seed rows and the page's tables (docs/experiments/fig12.md).

    python benchmarks/fig12_tables.py rows runs/fig12_cpu benchmarks/results/fig12_cpu_seed1.csv --seed 1 \
        --keep benchmarks/results/fig12_cpu_runs
    python benchmarks/fig12_tables.py table benchmarks/results/fig12_cpu_seed*.csv
    srl plot benchmarks/results/fig12_cpu_runs --split noise_dims     # the curves of every kept seed

``rows``: a CSV row per run of a Figure 12 grid (its cell: task, N_m and the grid's method label; its seed; its
final and best evaluation return; the frames it reached), the rows a slice commits so that a later session adds
to them (``runs/`` is not kept); with ``--keep DIR`` each run's config.yaml and eval.csv, the two files
``srl plot``, ``srl table`` and ``srl stats`` read, are copied under DIR at the same relative path. ``table``:
per cell, the mean score over seeds (``--protocol``: the mean of each run's last three evaluations, or its last)
with its 95% exact percentile-bootstrap interval, and each seed's value, then each reading's comparison: the
difference of mean scores, SRL as their update steps it minus their method, with the exact bootstrap interval,
Welch's interval and the exact permutation p (``srl.analysis.stats.compare``), and the pages' verdict
(separated where Welch's interval excludes 0 and p <= 0.05). ``rescore`` fills the last-three score of rows
written before it existed, from the kept runs.
"""

from pathlib import Path

import numpy as np

from srl.analysis.seed_rows import command_line, final_rows, read_cells, rescore, score, write_rows as write_csv
from srl.analysis.stats import bootstrap_interval, compare, method_line

FIELDS = ["task", "noise_dims", "method", "seed", "final_return", "best_return", "last3_return", "frames",
          "num_train_frames"]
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


def method_label(run):
    """The grid's method label: the last part of the variant folder (``cartpole_noise_dims1_kemertas_nonorm``)."""
    variant = run.method.split("/")[0]
    _, sep, rest = variant.partition(f"noise_dims{run.config['noise_dims']}_")
    return rest if sep else run.method


def write_rows(runs_dir, out, seeds=None, keep=None):
    rows = [{**row, "noise_dims": run.config["noise_dims"], "method": method_label(run)}
            for run, row in final_rows(runs_dir, seeds, keep=keep)]
    return write_csv(out, FIELDS, rows)


def read_rows(paths, protocol="last3", seeds=None):
    """{(task, N_m, budget frames, method): {seed: score}} over the CSVs given; a seed found twice is refused."""
    cells = read_cells(paths, lambda r: (r["task"], int(r["noise_dims"]), int(r["num_train_frames"]), r["method"]),
                       lambda r: score(r, protocol))
    return {cell: {k: v for k, v in by_seed.items() if not seeds or k in seeds} for cell, by_seed in cells.items()}


def table(paths, protocol="last3", seeds=None, reps=20_000, seed=0):
    cells = {cell: values for cell, values in read_rows(paths, protocol, seeds).items() if values}
    what = {"last3": "the mean of each run's last three evaluations", "final": "each run's last evaluation"}[protocol]
    lines = [f"Evaluation return (of 200), {what}: the mean over seeds with its 95% percentile-bootstrap interval "
             "(srl.analysis.stats: exact where the resamples are few), and each seed's value.", "",
             "| task | N_m | frames | method | seeds | mean [95% CI] | per seed |", "|---" * 7 + "|"]
    order = list(METHODS)
    for cell in sorted(cells, key=lambda c: (c[0], c[1], c[2], order.index(c[3]) if c[3] in order else 99)):
        task, n, frames, method = cell
        values = [v for _, v in sorted(cells[cell].items())]
        low, high, _ = bootstrap_interval(values, reps=reps, seed=seed)
        lines.append(f"| `{task}` | {n} | {frames // 1000}k | {METHODS.get(method, method)} | {len(values)} | "
                     f"{np.mean(values):.1f} [{low:.1f}, {high:.1f}] | {' '.join(f'{v:.0f}' for v in values)} |")
    lines += ["", "Each reading: SRL as their update steps it minus their method. " + method_line(), "",
              "| task | N_m | frames | reading | SRL - theirs | bootstrap 95% | Welch 95% | p | verdict |",
              "|---" * 9 + "|"]
    for task, n, frames in sorted({c[:3] for c in cells}):
        for reading, (ours, theirs) in READINGS.items():
            a, b = cells.get((task, n, frames, ours)), cells.get((task, n, frames, theirs))
            if not a or not b:
                continue
            where = f"| `{task}` | {n} | {frames // 1000}k | {reading} |"
            if min(len(a), len(b)) < MIN_SEEDS:
                lines.append(f"{where} - | - | - | - | too few seeds ({min(len(a), len(b))}) |")
                continue
            c = compare(list(a.values()), list(b.values()), reps, seed)
            lead = " (SRL ahead)" if c.separated and c.difference > 0 else " (theirs ahead)" if c.separated else ""
            lines.append(f"{where} {c.difference:+.1f} | [{c.bootstrap[0]:+.1f}, {c.bootstrap[1]:+.1f}] | "
                         f"[{c.welch[0]:+.1f}, {c.welch[1]:+.1f}] | {c.p:.3g} | {c.verdict()}{lead} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser, _, _ = command_line(__doc__.splitlines()[0])
    args = parser.parse_args(argv)
    if args.command == "rows":
        written = write_rows(Path(args.runs_dir), args.out, set(args.seed or ()), args.keep)
        print(f"{len(written)} rows to {args.out}")
    elif args.command == "rescore":
        missing = rescore(args.csv, args.kept, method_label, lambda row: row["method"])
        print(f"last3_return filled; {len(missing)} rows had no kept run"
              + "".join(f"\n  {path}: {key}" for path, key in missing[:20]))
    else:
        seeds = {int(k) for k in args.seeds.split(",")} if args.seeds else None
        print(table([Path(p) for p in args.csv], args.protocol, seeds, args.reps), end="")


if __name__ == "__main__":
    main()
