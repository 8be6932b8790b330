"""The sweep's overhead: the smoke grid through `srl sweep` on a local Ray instance against its runs one after
another by hand (`srl train` each), measured side by side in one run, each in a fresh runs directory.

    python benchmarks/bench_sweep.py [--grid smoke] [--repeats 1]

Target: sweep time <= 1.3x the sequential time. On a machine with as many cores as runs the sweep runs them in
parallel and comes out faster; the ratio also shows what Ray's start-up (a few seconds) costs a small grid.
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from srl.sweep.grid import load_grid


def timed(command):
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grid", default="smoke")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    by_hand, swept = [], []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
            runs = load_grid(args.grid, a).runs
            by_hand.append(sum(timed([sys.executable, "-m", "srl.cli", "train", *run.overrides, "--quiet"])
                               for run in runs))
            swept.append(timed([sys.executable, "-m", "srl.cli", "sweep", f"experiment={args.grid}",
                                f"--runs-dir={b}"]))
            assert all((Path(b) / run.run_dir.relative_to(a) / "eval.csv").is_file() for run in runs)
    hand, sweep = min(by_hand), min(swept)
    print(f"{args.grid}: {len(runs)} runs; one after another by hand {hand:.1f} s, srl sweep on local Ray "
          f"{sweep:.1f} s; ratio {sweep / hand:.2f} (target <= 1.3)")


if __name__ == "__main__":
    main()
