"""Does bf16 autocast change what the agent learns? fp32 and bf16 runs side by side, same seeds.

    python benchmarks/bf16_learning.py                       # the quickstart setting, 3 seeds each
    python benchmarks/bf16_learning.py --seeds 1 --extra obs=pixels num_train_frames=20000 batch_size=128

Prints each run's evaluation returns by frame and the per-precision mean of the final evaluation, with
the wall time of each run (the same machine, one after the other).
"""

import argparse
import csv
import tempfile
import time

from srl.cli import QUICKSTART
from srl.config import load_config
from srl.train.trainer import Trainer


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--extra", nargs="*", default=[], help="more key=value overrides")
    args = parser.parse_args()
    runs_dir = tempfile.mkdtemp(prefix="bf16_learning_")
    results = {}
    for precision in ("fp32", "bf16"):
        for seed in range(1, args.seeds + 1):
            overrides = QUICKSTART + args.extra + [f"precision={precision}", f"seed={seed}",
                                                   f"runs_dir={runs_dir}", f"experiment={precision}"]
            started = time.perf_counter()
            run_dir = Trainer(load_config(overrides), quiet=True).run()
            with open(run_dir / "eval.csv", newline="") as f:
                curve = [(int(r["frame"]), float(r["episode_reward"])) for r in csv.DictReader(f)]
            results[precision, seed] = (curve, time.perf_counter() - started)
            print(f"{precision} seed {seed}: " + "  ".join(f"{frame}:{ret:.0f}" for frame, ret in curve)
                  + f"   ({results[precision, seed][1]:.0f} s)", flush=True)
    print(f"\n{'precision':<10}{'final eval return (mean over seeds)':>38}{'per seed':>30}{'mean s/run':>12}")
    for precision in ("fp32", "bf16"):
        finals = [results[precision, s][0][-1][1] for s in range(1, args.seeds + 1)]
        seconds = sum(results[precision, s][1] for s in range(1, args.seeds + 1)) / args.seeds
        print(f"{precision:<10}{sum(finals) / len(finals):>38.1f}{' '.join(f'{v:.0f}' for v in finals):>30}"
              f"{seconds:>12.0f}")
    print(f"(runs in {runs_dir})")


if __name__ == "__main__":
    main()
