"""The SRL-readings screen's per-seed rows and the page's table (docs/experiments/srl-readings.md).

    srl sweep experiment=srl_readings --only task=quickstart --only seed=1
    srl probe runs/srl_readings/*/dmc/cartpole_swingup/*/seed1 --out benchmarks/results/srl_readings_probe_seed1
    python benchmarks/readings_tables.py rows runs/srl_readings benchmarks/results/srl_readings_seed1.csv \
        --task dmc/cartpole_swingup --seed 1 --keep benchmarks/results/srl_readings_runs
    python benchmarks/readings_tables.py table benchmarks/results/srl_readings_*.csv \
        --probe benchmarks/results/srl_readings_probe_*/probe.json
    python benchmarks/readings_tables.py curves benchmarks/results/srl_readings_runs docs/figures/srl_readings.png
    python benchmarks/readings_tables.py table benchmarks/results/srl_readings_*.csv \
        --reading drqv2,default,coef01,latent_head,latent_encoder      # the follow-up: its readings, every seed

``rows``: a CSV row per run of a readings grid (its reading: the folder above its task folders, as the grid names
it; task, seed, final and best evaluation return, the frames it reached, and its time per update: the seconds its
train.csv timed updating over the updates made in those rounds, compilation and all; and SRL's own log at the end
of training: its target, the latent distance it acts on, the trunk's saturation), the rows a slice commits
(``runs/`` is not kept); ``--keep DIR`` copies each run's config.yaml and eval.csv under DIR, for ``srl plot`` and
``srl stats``.

``table``: per task and budget, a row per reading: the mean score over seeds (``--protocol``: the mean of each
run's last three evaluations, the pages' primary score, or its last one) with its 95% exact percentile-bootstrap
interval (``srl.analysis.stats``), each seed's value, milliseconds per update, and, given ``--probe``, the mean over
the row's seeds of the latent's probe figures (spread, effective rank, saturation, value alignment, task R^2:
``docs/probes.md``). Then each reading against the backbone alone and against SRL's default: the difference of
mean scores with the exact bootstrap interval, Welch's interval and the exact permutation p (``compare``), the
pages' verdict (separated: Welch excludes 0 and p <= 0.05), and whether the issue's follow-up rule picks it: its mean inside DrQ-v2's interval or above it (a reading that does
not slow the backbone), or above the default's mean by more than its own spread (the sample std over seeds); the
two controls are never picked, the rule's verdict on them is said beside. Then the rule for SRL's default: the
readings whose mean interval lies wholly above the default's on every task and budget both ran (none, or their names).
Last, SRL's own log per row, mean over seeds. ``--reading a,b`` keeps those readings only: the follow-up's table,
its readings at every seed they ran, without the screen's others; ``--seeds 6,7,8,9,10`` keeps those seeds only
(the confirmation's fresh seeds), and ``--margin M`` adds each reading's two one-sided test of equivalence with
DrQ-v2 within +-M (a margin written down before those seeds ran). ``rescore CSV... --kept DIR`` fills the
last-three score of rows written before it existed, from the kept runs' eval.csv.

``curves``: the kept runs' mean evaluation return over seeds (each seed faintly), a row of panels per task and budget,
a panel per group of readings (the controls; which latent, how strongly, when; the target; f_theta and the model),
each with DrQ-v2 alone and the default beside them.
"""

import csv
from pathlib import Path

import numpy as np

from srl.analysis.seed_rows import command_line, final_rows, read_cells, rescore, score, write_rows as write_csv
from srl.analysis.speed import speed
from srl.analysis.stats import bootstrap_interval, compare, equivalent, method_line

# SRL's own log at the end of training (train.csv): its target, the latent distance it acts on, and the share of the
# trunk's tanh units saturated; where the loss drives the latent, not only how the returns came out.
LOGGED = [("bisim_target", "target"), ("latent_distance", "latent distance"), ("trunk_saturation", "saturation")]
LOG_TAIL = 0.1  # the last tenth of the rounds that logged a column: the loss as training left it
FIELDS = ["task", "reading", "agent", "seed", "final_return", "best_return", "last3_return", "frames",
          "num_train_frames",
          "updates", "ms_per_update", *(column for column, _ in LOGGED)]
BACKBONE, DEFAULT = "drqv2", "default"  # the grid's labels of DrQ-v2 alone and of SRL at its defaults
# The controls say what the objective does; they are no readings of SRL, so the follow-up never takes them
# (coef0 sends no gradient: on another task it is DrQ-v2 with other random streams, the backbone's own noise).
CONTROLS = ("coef0", "margin_only")
PROBED = [("spread", "spread"), ("effective_rank", "eff. rank"), ("saturation", "saturation"),
          ("value_alignment", "value align."), ("task_r2", "task R^2")]
MIN_SEEDS = 3  # fewer seeds a side make no interval worth the name: said, not judged
# The curves' panels, each with DrQ-v2 alone and the default beside its readings; a reading named in none of them
# is drawn in a last panel of its own, so nothing the grid ran is left out.
PANELS = {"the controls": ["coef0", "margin_only"],
          "which latent, how strongly, when": ["latent_head", "latent_encoder", "latent_pretanh", "coef05", "coef01",
                                               "step_before"],
          "the target": ["mean_margin", "consecutive", "T1", "T3", "mu_c02", "huber"],
          "f_theta and the latent model": ["eps_nll", "eps_fixed", "probabilistic"]}
COLOURS = ["C0", "C1", "C2", "C4", "C5", "C6", "C8", "C9", "C7", "0.6"]  # a panel's readings; C3 is the default's


def reading_of(path, task):
    """The grid's label of a run: the folder above its task folders (``runs/srl_readings/<reading>/dmc/
    cartpole_swingup/<agent>/seed<k>``), as both a run and the probe row naming its folder have it."""
    return Path(path).parts[-(len(task.split("/")) + 3)]


def update_time(run):
    """(updates, milliseconds per update) over the rounds train.csv timed (rows from before those columns, in a
    run resumed across versions, time nothing); (0, nan) where nothing was timed."""
    train_csv = run.path / "train.csv"
    if not train_csv.is_file():
        return 0, float("nan")
    untimed = updates = 0
    with open(train_csv, newline="") as f:
        for row in csv.DictReader(f):
            updates = int(float(row["update"]))
            if not row.get("frames_per_hour"):
                untimed = updates
    seconds, timed = speed(train_csv)["update_s"], updates - untimed
    return timed, (1000.0 * seconds / timed if timed and seconds else float("nan"))


def logged_at_end(run):
    """{column: its mean over the last tenth of the train.csv rows that logged it} for LOGGED; "" where none did
    (DrQ-v2 alone, or a run before its first update)."""
    train_csv, values = run.path / "train.csv", {column: [] for column, _ in LOGGED}
    if train_csv.is_file():
        with open(train_csv, newline="") as f:
            for row in csv.DictReader(f):
                for column in values:
                    if row.get(column):
                        values[column].append(float(row[column]))
    tails = {column: v[-max(1, int(round(LOG_TAIL * len(v)))):] for column, v in values.items()}
    return {column: f"{np.mean(v):.4g}" if v else "" for column, v in tails.items()}


def write_rows(runs_dir, out, seeds=None, keep=None, tasks=None):
    rows = []
    for run, row in final_rows(runs_dir, seeds, tasks, keep):
        updates, ms = update_time(run)
        rows.append({**row, "reading": reading_of(run.path, run.task), "agent": run.config["agent"]["name"],
                     "updates": updates, "ms_per_update": f"{ms:.3f}", **logged_at_end(run)})
    return write_csv(out, FIELDS, rows)


def read_rows(paths, protocol="last3", seeds=None):
    """{(task, budget frames, reading): {seed: (score, ms per update, {logged column: value or NaN})}}, finished runs
    only (of ``seeds``, where given); a seed found twice is refused. Rows from before the logged columns have NaN
    there."""
    cells = read_cells(paths, lambda r: (r["task"], int(r["num_train_frames"]), r["reading"]),
                       lambda r: (score(r, protocol), float(r["ms_per_update"]),
                                  {c: float(r[c]) if r.get(c) else np.nan for c, _ in LOGGED}))
    cells = {cell: {k: v for k, v in by_seed.items() if not seeds or k in seeds} for cell, by_seed in cells.items()}
    return {cell: by_seed for cell, by_seed in cells.items() if by_seed}


def probe_figures(paths):
    """{(task, reading, seed): the latent's figures at the run's latest probed frame} over the probe.json files."""
    from srl.probe import run as probe

    rows = probe.final_rows([row for path in paths for row in probe.read_rows(path)])
    return {(r.task, reading_of(r.run, r.task), r.seed): r.figures["latent"] for r in rows}


def probe_cell(probed, cell, seeds):
    """{metric: mean over the cell's seeds that were probed}, NaN where none was."""
    figures = [probed[(cell[0], cell[2], seed)] for seed in seeds if (cell[0], cell[2], seed) in probed]
    return {metric: float(np.mean([f[metric] for f in figures if f.get(metric) is not None] or [np.nan]))
            for metric, _ in PROBED}


def in_order(cells, task, frames):
    """One task's cells: DrQ-v2 alone, SRL's default, then the readings by name."""
    here = [c for c in cells if c[:2] == (task, frames)]
    return sorted(here, key=lambda c: (c[2] != BACKBONE, c[2] != DEFAULT, c[2]))


def table(paths, probe_paths=(), reps=20_000, seed=0, readings=None, protocol="last3", seeds=None, margin=None):
    cells = read_rows(paths, protocol, seeds)
    if readings:  # the follow-up's table: its readings at all their seeds, the screen's others left out
        unknown = set(readings) - {cell[2] for cell in cells}
        if unknown:
            raise SystemExit(f"readings_tables: no rows of {', '.join(sorted(unknown))} in these files; name "
                             "readings the grid ran (its reading axis), or leave --reading out")
        cells = {cell: by_seed for cell, by_seed in cells.items() if cell[2] in readings}
    probed = probe_figures(probe_paths) if probe_paths else {}
    scores = {cell: [v[0] for _, v in sorted(by_seed.items())] for cell, by_seed in cells.items()}  # in seed order
    intervals = {cell: bootstrap_interval(scores[cell], reps=reps, seed=seed)[:2] for cell in cells}
    what = {"last3": "the mean of each run's last three evaluations", "final": "each run's last evaluation"}[protocol]
    lines = [f"Evaluation return, {what}: the mean over seeds with its 95% percentile-bootstrap interval "
             "(srl.analysis.stats, exact: 27 equally likely resamples at 3 seeds, 3,125 at 5), each seed's value, "
             "and milliseconds per update (mean over seeds)"
             + ("; the latent's probe figures, mean over the row's seeds." if probed else ".")
             + " A percentile bootstrap of 3 seeds spans about the lowest to the highest seed and covers less "
             "often than it says (docs/results.md).", ""]
    head = ["task", "frames", "reading", "seeds", "mean [95% CI]", "per seed", "ms/update"]
    head += [name for _, name in PROBED] if probed else []
    lines += ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    groups = sorted({cell[:2] for cell in cells})
    for task, frames in groups:
        for cell in in_order(cells, task, frames):
            by_seed = cells[cell]
            times = [v[1] for v in by_seed.values()]
            ms = np.nanmean(times) if any(np.isfinite(m) for m in times) else None
            low, high = intervals[cell]
            row = [f"`{task}`", f"{frames // 1000}k", cell[2], str(len(by_seed)),
                   f"{np.mean(scores[cell]):.0f} [{low:.0f}, {high:.0f}]", " ".join(f"{v:.0f}" for v in scores[cell]),
                   "-" if ms is None else f"{ms:.1f}"]
            if probed:
                figures = probe_cell(probed, cell, by_seed)
                row += ["-" if not np.isfinite(figures.get(metric, np.nan)) else
                        f"{figures[metric]:.1f}" if metric == "effective_rank" else f"{figures[metric]:.2f}"
                        for metric, _ in PROBED]
            lines.append("| " + " | ".join(row) + " |")
    lines += associations(cells, groups, probed) if probed else []
    lines += ["", "Each reading against DrQ-v2 alone and against SRL's default, the difference of mean scores. "
              + method_line() + f" At least {MIN_SEEDS} seeds a side, or not judged. The follow-up rule (the issue's, "
              "applied once to the screen): the reading's mean inside DrQ-v2's interval or above it, or above the "
              "default's mean by more than its own spread (sample std over seeds)."
              + (f" Equivalence with DrQ-v2: two one-sided Welch tests against +-{margin:g} (alpha 0.05)."
                 if margin else ""), "",
              "| task | frames | reading | against | difference | bootstrap 95% | Welch 95% | p | verdict |"
              + (" equivalent? |" if margin else "") + " follow up? |",
              "|---" * (10 + bool(margin)) + "|"]
    for task, frames in groups:
        backbone, default = (task, frames, BACKBONE), (task, frames, DEFAULT)
        for cell in in_order(cells, task, frames):
            if cell == backbone:
                continue
            picked = follow_up(cells, scores, intervals, cell, backbone, default)
            for other, name in ((backbone, "DrQ-v2"), (default, "default")):
                if other not in cells or other == cell:
                    continue
                row = [f"`{task}`", f"{frames // 1000}k", cell[2], name]
                fewest = min(len(scores[cell]), len(scores[other]))
                if fewest < MIN_SEEDS:
                    row += [f"{np.mean(scores[cell]) - np.mean(scores[other]):+.0f}", "-", "-", "-",
                            f"too few seeds ({fewest})"]
                else:
                    c = compare(scores[cell], scores[other], reps, seed)
                    lead = (" (ahead)" if c.difference > 0 else " (behind)") if c.separated else ""
                    row += [f"{c.difference:+.0f}", f"[{c.bootstrap[0]:+.0f}, {c.bootstrap[1]:+.0f}]",
                            f"[{c.welch[0]:+.0f}, {c.welch[1]:+.0f}]", f"{c.p:.2g}", c.verdict() + lead]
                if margin:
                    if other == backbone and fewest >= MIN_SEEDS:
                        ok, p = equivalent(scores[cell], scores[other], margin)
                        row.append(f"{'yes' if ok else 'not shown'} (p {p:.2g})")
                    else:
                        row.append("-")
                row.append(picked if other == backbone or backbone not in cells else "")
                lines.append("| " + " | ".join(row) + " |")
    lines += default_rule(cells, intervals, groups)
    return "\n".join(lines + logged_table(cells, groups)) + "\n"


def default_rule(cells, intervals, groups):
    """The issue's rule for SRL's default: a reading takes its place only if it beats the default on every task and
    budget it ran beside it, its mean's interval wholly above the default's (intervals that do not overlap, a
    stricter test than a difference interval excluding 0), with at least MIN_SEEDS seeds a side on each."""
    verdicts, winners = [], []
    for name in sorted({cell[2] for cell in cells} - {BACKBONE, DEFAULT} - set(CONTROLS)):
        beats, not_yet = [], []
        for task, frames in groups:
            cell, default = (task, frames, name), (task, frames, DEFAULT)
            if cell not in cells or default not in cells:
                continue
            where = f"`{task}` {frames // 1000}k"
            if min(len(cells[cell]), len(cells[default])) < MIN_SEEDS:
                not_yet.append(f"{where} (too few seeds)")
                continue
            low, high = intervals[cell][0], intervals[default][1]
            (beats if low > high else not_yet).append(f"{where} ({low:.0f} {'>' if low > high else '<='} {high:.0f})")
        said = [f"{word} on {', '.join(where)}" for word, where in (("above", beats), ("not", not_yet)) if where]
        if said:
            verdicts.append(f"`{name}`: " + "; ".join(said))
            winners += [f"`{name}`"] if beats and not not_yet else []
    if not verdicts:
        return []
    return ["", "The rule for SRL's default: a reading replaces it only if, on every task and budget both ran, the "
            "lower end of the reading's mean interval is above the upper end of the default's (intervals that do "
            f"not overlap, at least {MIN_SEEDS} seeds a side). " + (f"Passed by {', '.join(winners)}." if winners
                                                                     else "No reading passes it.")
            + " Per reading, the low end of its interval against the high end of the default's: "
            + "; ".join(verdicts) + "."]


def logged_table(cells, groups):
    """SRL's own log at the end of training, mean over each row's seeds that logged it; nothing where no row did."""
    def mean(cell, column):
        logged = [v[2][column] for v in cells[cell].values() if np.isfinite(v[2][column])]
        return f"{np.mean(logged):.3g}" if logged else "-"

    rows = [[f"`{cell[0]}`", f"{cell[1] // 1000}k", cell[2], *(mean(cell, c) for c, _ in LOGGED)]
            for task, frames in groups for cell in in_order(cells, task, frames)]
    if all(value == "-" for row in rows for value in row[3:]):
        return []
    head = ["task", "frames", "reading", *(name for _, name in LOGGED)]
    return ["", f"SRL's own log at the end of training (train.csv, the mean over the last {LOG_TAIL:.0%} of the rounds "
            "that logged it, then over seeds): its target, the latent distance it acts on, and the share of the "
            "critic trunk's tanh units saturated.", "", "| " + " | ".join(head) + " |", "|---" * len(head) + "|",
            *("| " + " | ".join(row) + " |" for row in rows)]


def associations(cells, groups, probed):
    """Per task and budget, the Spearman correlation over its rows (readings) of the mean final return with each
    probe figure's mean: which property of the latent goes with the readings that learn, a description of these
    runs, not a cause."""
    from scipy.stats import spearmanr

    lines = []
    for task, frames in groups:
        here = in_order(cells, task, frames)
        means = [np.mean([v[0] for v in cells[cell].values()]) for cell in here]
        figures = [probe_cell(probed, cell, cells[cell]) for cell in here]
        said = []
        for metric, name in PROBED:
            pairs = [(m, f[metric]) for m, f in zip(means, figures) if np.isfinite(f.get(metric, np.nan))]
            if len(pairs) >= 5 and len({x for _, x in pairs}) > 1:
                rho = spearmanr(*zip(*pairs)).statistic
                said.append(f"{name} {rho:+.2f} ({len(pairs)})")
        if said:
            lines.append(f"\nOver the rows of `{task}` at {frames // 1000}k, the Spearman correlation of the mean "
                         "score with each probe figure (rows probed): " + ", ".join(said) + ".")
    return lines


def follow_up(cells, scores, intervals, cell, backbone, default):
    """The issue's rule for a reading's follow-up runs, or why it cannot be judged yet."""
    compared = [c for c in (cell, backbone, default) if c in cells]
    fewest = min(len(scores[c]) for c in compared)
    if fewest < MIN_SEEDS:
        return f"too few seeds ({fewest})"
    mean, picked = np.mean(scores[cell]), []
    if backbone in cells and mean >= intervals[backbone][0]:
        picked.append("inside DrQ-v2's interval or above")
    if default in cells and cell != default and mean - np.mean(scores[default]) > np.std(scores[cell], ddof=1):
        picked.append("above the default by more than its spread")
    verdict = "yes: " + "; ".join(picked) if picked else "no"
    return f"a control, not followed up (the rule alone: {verdict})" if cell[2] in CONTROLS else verdict


def curves(kept, out):
    """Draws the kept runs' mean evaluation return (each seed faintly), a block of rows per task and budget, a panel per
    group of PANELS that ran there; returns {(task, budget, panel title): [line labels]}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from srl.analysis.plot import draw_mean
    from srl.analysis.runs import find_runs

    by_cell = {}
    for run in find_runs(kept):
        cell = by_cell.setdefault((run.task, run.num_train_frames), {})
        cell.setdefault(reading_of(run.path, run.task), []).append(run)
    named = {r for readings in PANELS.values() for r in readings} | {BACKBONE, DEFAULT}
    rest = sorted({r for readings in by_cell.values() for r in readings} - named)
    panels = {**PANELS, **({"other readings": rest} if rest else {})}
    # A task's panels: those where one of its readings ran (a follow-up task ran a few), or the first alone where
    # none did, so a panel of the backbone and the default only is drawn once, not once a group.
    shown = {cell: [(title, names) for title, names in panels.items() if set(names) & set(readings)]
             or list(panels.items())[:1] for cell, readings in by_cell.items()}
    across = 2  # panels a row; a task's panels share its rows
    down = {cell: -(-len(here) // across) for cell, here in shown.items()}
    fig, axes = plt.subplots(sum(down.values()), across, figsize=(5.6 * across, 3.6 * sum(down.values())),
                             squeeze=False)
    drawn, first_row = {}, 0
    for (task, budget), readings in sorted(by_cell.items()):
        here = shown[(task, budget)]
        block = list(axes[first_row:first_row + down[(task, budget)]].flat)
        first_row += down[(task, budget)]
        for ax, (title, names) in zip(block, here):
            labels = drawn.setdefault((task, budget, title), [])
            for k, reading in enumerate([BACKBONE, DEFAULT, *names]):
                if reading not in readings:
                    continue
                color, width = {BACKBONE: ("0.2", 2.2), DEFAULT: ("C3", 2.2)}.get(
                    reading, (COLOURS[(k - 2) % len(COLOURS)], 1.3))
                draw_mean(ax, readings[reading], "episode_reward", reading, color, seeds=True, linewidth=width)
                labels.append(reading)
            ax.set_title(f"{task}, {budget // 1000}k: {title}", fontsize="medium")
            ax.set_xlabel("frames")
            ax.set_ylabel("evaluation return")
            ax.legend(fontsize="small")
        for ax in block[len(here):]:
            ax.axis("off")
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return drawn


def main(argv=None):
    parser, rows, tables = command_line(__doc__.splitlines()[0])
    rows.add_argument("--task", action="append", help="only this task, e.g. dmc/cartpole_swingup (repeatable)")
    tables.add_argument("--probe", nargs="+", default=(), help="probe.json files that srl probe wrote")
    tables.add_argument("--reading", action="append", help="only these readings, comma-separated (repeatable)")
    tables.add_argument("--margin", type=float, help="test each reading's equivalence with DrQ-v2 within +-M (TOST)")
    drawing = parser.commands.add_parser("curves")
    drawing.add_argument("kept", help="the runs kept by rows --keep")
    drawing.add_argument("out", help="the image to write")
    args = parser.parse_args(argv)
    if args.command == "curves":
        for (task, budget, title), labels in curves(Path(args.kept), args.out).items():
            print(f"{task}, {budget // 1000}k, {title}: {', '.join(labels) or 'nothing'}")
        return
    if args.command == "rows":
        written = write_rows(Path(args.runs_dir), args.out, set(args.seed or ()), args.keep, set(args.task or ()))
        print(f"{len(written)} rows to {args.out}")
    elif args.command == "rescore":
        missing = rescore(args.csv, args.kept, lambda run: reading_of(run.path, run.task), lambda row: row["reading"])
        print(f"last3_return filled; {len(missing)} rows had no kept run"
              + "".join(f"\n  {path}: {key}" for path, key in missing[:20]))
    else:
        readings = {r for given in args.reading or () for r in given.split(",") if r}
        seeds = {int(k) for k in args.seeds.split(",")} if args.seeds else None
        print(table([Path(p) for p in args.csv], [Path(p) for p in args.probe], args.reps, readings=readings,
                    protocol=args.protocol, seeds=seeds, margin=args.margin), end="")


if __name__ == "__main__":
    main()
