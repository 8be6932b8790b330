"""The ``srl`` command: ``srl train [key=value ...]``, ``srl doctor``."""

import argparse
import sys

from srl.errors import NonFiniteLoss, UserError

# `srl train` with no arguments: DrQ-v2 from states on cartpole balance, small enough to watch learn on a
# laptop CPU in a few minutes. Any argument switches back to the paper's defaults (pixels, Table 3).
QUICKSTART = ["experiment=quickstart", "task=dmc/cartpole_balance", "obs=states", "frame_stack=1",
              "hidden_dim=256", "num_train_frames=40000", "eval_every_frames=10000", "num_eval_episodes=5",
              "stddev_schedule=linear(1.0,0.1,10000)"]


def main(argv=None):
    parser = argparse.ArgumentParser(prog="srl", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    train = commands.add_parser("train", help="train an agent (resumes if its run directory has a checkpoint)")
    train.add_argument("overrides", nargs="*", help="Hydra-style key=value overrides, e.g. agent=srl seed=3")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    commands.add_parser("doctor", help="render one frame per installed suite; print GL backend and versions")
    args, extra = parser.parse_known_args(argv)
    flags = [item for item in extra if item.startswith("-")]
    if flags or (extra and args.command != "train"):
        parser.error(f"unrecognized arguments: {' '.join(flags or extra)}")
    try:
        if args.command == "train":
            return _train(args.overrides + extra, args.quiet)
        if args.command == "doctor":
            from srl.doctor import doctor

            return doctor()
    except NonFiniteLoss as error:
        print(f"srl: stopped: {error}", file=sys.stderr)
        return 1
    except UserError as error:
        print(f"srl: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("srl: interrupted; relaunch the same command to resume from the last checkpoint", file=sys.stderr)
        return 130
    return 0


def _train(overrides, quiet):
    from srl.config import load_config

    if not overrides:
        print("srl: no arguments, so running the quickstart: " + " ".join(QUICKSTART), file=sys.stderr)
        overrides = QUICKSTART
    cfg = load_config(overrides)
    from srl.train.trainer import Trainer

    run_dir = Trainer(cfg, quiet=quiet).run()
    print(f"done: {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
