"""The srl command: one subcommand each for training, the results tools, sweeps, probes and the checks
(``main``); what ``srl --help`` prints is DESCRIPTION and EPILOG, written for a terminal."""

import argparse
import os
import sys

from srl.errors import NonFiniteLoss, Terminated, UserError

# `srl train` with no arguments: SRL, the paper's method, from states on cartpole swing-up: small enough to
# watch learn on a laptop CPU (about 7 minutes on 2 cores). Any argument brings back the paper's defaults.
# The `quickstart` grid runs this setting for SRL and DrQ-v2 over three seeds (a test keeps the two in step).
QUICKSTART = ["experiment=quickstart", "agent=srl", "task=dmc/cartpole_swingup", "obs=states", "frame_stack=1",
              "hidden_dim=256", "num_train_frames=60000", "eval_every_frames=10000", "num_eval_episodes=5",
              "stddev_schedule=linear(1.0,0.1,25000)"]


DESCRIPTION = ("Representation learning for sparse-reward RL from pixels: SRL (weak bisimulation) and its baselines "
               "on the DrQ-v2 backbone. Train runs, then read them: tables, curves, statistics, probes and figures.")
EPILOG = ("Start with 'srl train' (SRL on cartpole swing-up from states, about 7 minutes on 2 cores) and "
          "'srl doctor' (can this machine render?); 'srl <command> --help' tells each command's options, and "
          "'srl keys' every key=value that training takes.")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="srl", description=DESCRIPTION, epilog=EPILOG)
    commands = parser.add_subparsers(dest="command", required=True, metavar="<command>", title="commands")
    train = commands.add_parser("train", help="train an agent (resumes if its run directory has a checkpoint)")
    train.add_argument("overrides", nargs="*", help="Hydra-style key=value overrides, e.g. agent=srl seed=3")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    table = commands.add_parser("table", help="the paper's Table 4 layout (mean ± std over seeds) from run directories")
    table.add_argument("dir", help="a directory of runs, e.g. runs/table4")
    table.add_argument("--metric", default="reward", choices=["reward", "success"])
    table.add_argument("--protocol", default="best", choices=["best", "final", "last3"],
                       help="best: each seed's best evaluation over training (Table 4); final: its last one; "
                       "last3: the mean of its last three")
    table.add_argument("--format", default="markdown", choices=["markdown", "latex", "csv"])
    table.add_argument("--per-seed", action="store_true", help="each cell also lists its seeds' values, in seed order")
    table.add_argument("--save", action="store_true",
                       help="also write every metric, protocol and format to <dir>/tables/")
    plot = commands.add_parser("plot", help="learning curves (mean ± std over seeds) from run directories")
    plot.add_argument("dir", help="a directory of runs, e.g. runs/table4")
    plot.add_argument("--metric", default="reward", choices=["reward", "success"])
    plot.add_argument("--out", help="image path (default: <dir>/curves.png, <dir>/curves_success.png)")
    plot.add_argument("--no-reference", action="store_true", help="leave out the published DrQ-v2 curves")
    plot.add_argument("--columns", type=int, default=4, help="panels per row (default 4)")
    plot.add_argument("--split", metavar="KEY", help="a panel per task and value of this config key, e.g. "
                      "noise_dims (Figure 12's layout)")
    plot.add_argument("--seeds", action="store_true", help="draw each seed's curve faintly instead of shading one std")
    plot.add_argument("--train", metavar="COLUMN", help="a training diagnostic instead of the return: a column of "
                      "train.csv (e.g. srl_loss, trunk_saturation, revbis_c_next), each run's mean per bin")
    plot.add_argument("--bin", type=int, metavar="FRAMES", help="--train's bin width (default: a twentieth of the "
                      "budget)")
    stats = commands.add_parser("stats", help="IQM, median, mean, optimality gap with bootstrap CIs, and "
                                "performance profiles (rliable)")
    stats.add_argument("dir", help="a directory of runs, e.g. runs/table4")
    stats.add_argument("--protocol", default="final", choices=["final", "last3", "best"],
                       help="final: each run's last evaluation; last3: the mean of its last three; best: its best")
    stats.add_argument("--against", metavar="METHOD", help="also print each method's difference from METHOD on "
                       "each task, in the task's return: the exact percentile bootstrap interval where resamples "
                       "are few, Welch's t interval (unequal variances) and the exact two-sided permutation p")
    stats.add_argument("--reps", type=int, default=2000, help="bootstrap resamples (default 2000)")
    stats.add_argument("--seed", type=int, default=0, help="the bootstrap's seed")
    stats.add_argument("--out", help="profile image (default: <dir>/profiles.png)")
    similar = commands.add_parser("similarity", help="the evaluation states far apart in time that a trained "
                                  "encoder puts closest (Fig. 8)")
    similar.add_argument("run", help="a finished run directory, runs/.../seed<k>")
    similar.add_argument("--states", type=int, default=500, help="consecutive evaluation states (default 500)")
    similar.add_argument("--gap", type=int, default=250, help="least |i - j| of a pair (default 250)")
    similar.add_argument("--pairs", type=int, default=5, help="pairs shown (default 5)")
    similar.add_argument("--out", help="image path (default: <run>/similarity.png, with a .csv of the pairs)")
    heat = commands.add_parser("heatmap", help="Grad-CAM of the last conv layer over evaluation frames (Fig. 9)")
    heat.add_argument("runs", nargs="+", help="finished pixel runs of one task: a row each, one colour scale")
    heat.add_argument("--frames", type=int, default=4, help="frames per run (default 4)")
    heat.add_argument("--every", type=int, default=25, help="steps between the frames (default 25)")
    heat.add_argument("--out", help="image path (default: <first run>/heatmap.png)")
    probe = commands.add_parser("probe", help="what each run's representation knows of the true state: task "
                                "information, distractor leakage, collapse, metric alignment")
    probe.add_argument("runs", nargs="+", help="finished run directories, or directories of runs (a sweep's); "
                       "a probe.json that srl probe wrote adds its rows unprobed (slices probed apart, one table)")
    probe.add_argument("--states", type=int, default=1000, help="probe states per task, pooled over its runs "
                       "(default 1000)")
    probe.add_argument("--over-training", action="store_true", help="probe every weights/frame_<frame>.pt the runs kept "
                       "(keep_weights_every_frames) and draw the figures over training")
    probe.add_argument("--pool", choices=("policies", "uniform"), default="policies",
                       help="the probe states: visited by the runs' own policies, pooled (default), or by held "
                       "uniform random actions, one set per seed, the same whichever runs are probed with it")
    probe.add_argument("--variant-names", action="store_true", help="name every run after its grid variant first "
                       "(its config's experiment), as probing the grid's folder would: for a slice given by its "
                       "variant's folder, e.g. runs/probe_study/pendulum_noise_dims2, whose rows join the grid's")
    probe.add_argument("--out", help="where probe.json and the figure go (default: the first directory given; "
                       "needed with probe.json inputs)")
    sweep = commands.add_parser("sweep", help="run an experiment grid as Ray tasks, locally or on a cluster")
    sweep.add_argument("overrides", nargs="+", help="experiment=<grid> (one of srl's grids, experiments/<grid>.yaml of the working directory, or a path), then "
                       "key=value overrides for every run")
    sweep.add_argument("--address", default=os.environ.get("RAY_ADDRESS") or None,
                       help="join a Ray cluster: auto or host:port (default: $RAY_ADDRESS, as `ray job submit` "
                            "sets it, else a private local instance)")
    sweep.add_argument("--dry-run", action="store_true", help="list the runs and what each would do")
    sweep.add_argument("--retries", type=int, default=3, help="retries of a run whose process dies (default 3)")
    sweep.add_argument("--runs-dir", default="runs", help="where the grid's runs go (default runs)")
    sweep.add_argument("--only", action="append", default=[], metavar="AXIS=VALUE[,VALUE]",
                       help="run a slice of the grid: the named entries of one axis (a value, or a mapping "
                            "axis's label); repeatable, e.g. --only seed=2 --only agent=srl,dbc")
    sweep.add_argument("--progress-every", type=float, default=30.0, help="seconds between progress lines")
    commands.add_parser("keys", help="print the reference of every config key (docs/config-keys.md), from the schema")
    doctor = commands.add_parser("doctor", help="render one frame per installed suite (and dmc's backgrounds as "
                                 "PNGs); print GL backend and versions")
    doctor.add_argument("--out", help="folder for the background frames (default: <tmp>/srl-doctor)")
    theory = commands.add_parser("theory", help="check the paper's theory (Lemma 4.3, Theorems 4.4/4.5) on finite MDPs")
    theory.add_argument("action", choices=["check"])
    theory.add_argument("--mdps", type=int, default=50, help="random MDPs per family (default 50)")
    theory.add_argument("--states", type=int, default=6, help="states per MDP (default 6)")
    theory.add_argument("--actions", type=int, default=3, help="actions per MDP (default 3)")
    theory.add_argument("--gamma", type=float, default=0.9, help="discount factor (default 0.9)")
    theory.add_argument("--seed", type=int, default=0)
    args, extra = parser.parse_known_args(argv)
    flags = [item for item in extra if item.startswith("-")]
    if flags or (extra and args.command != "train"):
        parser.error(f"unrecognized arguments: {' '.join(flags or extra)}")
    try:
        if args.command == "train":
            return _train(args.overrides + extra, args.quiet)
        if args.command == "table":
            return _table(args)
        if args.command == "plot":
            return _plot(args)
        if args.command == "stats":
            return _stats(args)
        if args.command == "similarity":
            from srl.analysis.similarity import similarity

            out, pairs = similarity(args.run, args.out, args.states, args.gap, args.pairs)
            for i, j, distance in pairs:
                print(f"states {i} and {j}: latent distance {distance:.4f}")
            print(f"pairs side by side: {out}")
            return 0
        if args.command == "heatmap":
            from pathlib import Path

            from srl.analysis.heatmap import heatmaps

            out, scale = heatmaps(args.runs, args.out or Path(args.runs[0]) / "heatmap.png", args.frames, args.every)
            print(f"Grad-CAM of {len(args.runs)} run{'s' * (len(args.runs) > 1)} on one scale (max {scale:.4g}): {out}")
            return 0
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "probe":
            return _probe(args)
        if args.command == "keys":
            from srl.keys import keys_reference

            print(keys_reference(), end="")
            return 0
        if args.command == "doctor":
            from srl.doctor import doctor

            return doctor(args.out)
        if args.command == "theory":
            if args.mdps < 1 or args.states < 2 or args.actions < 1 or not 0 < args.gamma < 1:
                raise UserError("srl theory check needs --mdps >= 1, --states >= 2, --actions >= 1 and 0 < --gamma < 1")
            from srl.bisim.theory import report

            return report(n_mdps=args.mdps, n_states=args.states, n_actions=args.actions, gamma=args.gamma,
                          seed=args.seed)
    except NonFiniteLoss as error:
        print(f"srl: stopped: {error}", file=sys.stderr)
        return 1
    except UserError as error:
        print(f"srl: error: {error}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `srl sweep --dry-run | head`
        sys.stdout = open(os.devnull, "w")
        return 0
    except KeyboardInterrupt:
        print("srl: interrupted; relaunch the same command to resume from the last checkpoint", file=sys.stderr)
        return 143 if Terminated.received else 130
    return 0


def _table(args):
    from pathlib import Path

    from srl.analysis.runs import find_runs
    from srl.analysis.table import FORMATS, METRICS, PROTOCOLS, render

    runs = find_runs(args.dir)
    print(render(runs, args.metric, args.protocol, args.format, per_seed=args.per_seed), end="")
    if args.save:
        out = Path(args.dir) / "tables"
        out.mkdir(exist_ok=True)
        suffix = {"markdown": "md", "latex": "tex", "csv": "csv"}
        for metric in METRICS:
            for protocol in PROTOCOLS:
                for fmt in FORMATS:
                    try:
                        text = render(runs, metric, protocol, fmt)
                    except UserError:  # no success column on these suites
                        continue
                    (out / f"{metric}_{protocol}.{suffix[fmt]}").write_text(text)
        print(f"tables: {out}", file=sys.stderr)
    return 0


def _plot(args):
    from pathlib import Path

    from srl.analysis.plot import plot
    from srl.analysis.runs import find_runs

    if args.columns < 1:
        raise UserError("--columns must be at least 1")
    if args.bin is not None and not args.train:
        raise UserError("--bin sets --train's bins: name a train.csv column with --train, or leave --bin out")
    name = f"curves_{args.train}.png" if args.train else "curves.png" if args.metric == "reward" else "curves_success.png"
    out = Path(args.out) if args.out else Path(args.dir) / name
    panels = plot(find_runs(args.dir), out, args.metric, reference=not args.no_reference, columns=args.columns,
                  split=args.split, seeds=args.seeds, train=args.train, width=args.bin)
    what = "task" if args.split is None else "panel"
    print(f"curves of {len(panels)} {what}{'s' * (len(panels) > 1)}: {out}")
    return 0


def _stats(args):
    from pathlib import Path

    from srl.analysis.runs import find_runs

    if args.reps < 100:
        raise UserError("--reps must be at least 100 for a confidence interval to mean anything")
    try:
        from srl.analysis.stats import plot_profiles, report, score_matrices
        import rliable  # noqa: F401
    except ImportError:
        raise UserError('srl stats needs rliable: pip install -e ".[stats]"') from None
    matrices, tasks, notes = score_matrices(find_runs(args.dir), args.protocol)
    text, points, intervals = report(matrices, tasks, notes, args.protocol, args.reps, args.seed)
    print(text, end="")
    if args.against:
        from srl.analysis.stats import against

        print(against(matrices, tasks, args.against, seed=args.seed), end="")
    out = Path(args.out) if args.out else Path(args.dir) / "profiles.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    intervals_path = plot_profiles(matrices, out, points, intervals, args.reps, args.seed)
    print(f"performance profiles: {out}; interval estimates: {intervals_path}")
    return 0


def _probe(args):
    from pathlib import Path

    try:
        import sklearn  # noqa: F401
    except ImportError:
        raise UserError('srl probe needs scikit-learn: pip install -e ".[probe]"') from None
    from srl.probe.run import plot, probe, read_rows, table, write

    saved = [path for path in args.runs if path.endswith(".json")]
    runs = [path for path in args.runs if not path.endswith(".json")]
    if saved and not args.out:
        raise UserError("srl probe with probe.json files needs --out DIR: where the joined probe.json and figure go")
    if any(Path(path).resolve() == (Path(args.out or ".") / "probe.json").resolve() for path in saved):
        raise UserError(f"--out {args.out} would overwrite the probe.json it reads: give another directory")
    results = [row for path in saved for row in read_rows(path)]
    if runs:
        results += probe(runs, args.states, args.over_training, args.pool, args.variant_names)
    print(table(results), end="")
    out = Path(args.out) if args.out else Path(runs[0])
    print(f"figures: {write(results, out)}")
    if len({(r.method, r.task) for r in results}) > 1 or args.over_training:
        name = "probe_over_training.png" if args.over_training else "probe.png"
        print(f"figure: {plot(results, out / name, args.over_training)}")
    return 0


def _sweep(args):
    from srl.sweep.grid import load_grid, parse_only
    from srl.sweep.runner import describe, sweep

    names = [o.partition("=")[2] for o in args.overrides if o.startswith("experiment=")]
    if len(names) != 1:
        raise UserError("srl sweep takes one experiment=<grid>, e.g. srl sweep experiment=smoke")
    if args.retries < 0 or args.progress_every <= 0:
        raise UserError("--retries must be zero or more and --progress-every positive")
    extra = [o for o in args.overrides if not o.startswith("experiment=")]
    grid = load_grid(names[0], args.runs_dir, extra, parse_only(args.only))
    if args.dry_run:
        print(describe(grid))
        return 0
    failures = sweep(grid, args.address, args.retries, args.progress_every,
                     say=lambda line: print(line, flush=True))
    return 1 if failures else 0


def _train(overrides, quiet):
    from srl.config import load_config

    if not overrides:
        print("srl: no arguments, so running the quickstart: " + " ".join(QUICKSTART), file=sys.stderr)
        overrides = QUICKSTART
    cfg = load_config(overrides)
    from srl.training.trainer import Trainer

    run_dir = Trainer(cfg, quiet=quiet).run()
    print(f"done: {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
