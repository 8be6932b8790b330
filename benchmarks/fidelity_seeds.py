"""Per-seed results of the fidelity ablation, merged into ``benchmarks/results/fidelity_seeds.csv``.

    python benchmarks/fidelity_seeds.py runs/fidelity

A row per finished run: the variant, the task, the seed, its final evaluation return and its best. Rows already
in the file for other seeds are kept, so seeds finished in different sessions (or on different machines) add up;
a seeded CPU run is bit-for-bit repeatable, so a seed run twice gives the same row. Then prints, per variant
and task, the mean final and best over the seeds the file holds (the README's table).
"""

import csv
import sys
from pathlib import Path

import numpy as np

from srl.analysis.runs import find_runs

OUT = Path(__file__).resolve().parent / "results" / "fidelity_seeds.csv"
FIELDS = ("variant", "task", "seed", "final", "best", "frames")


def main(root):
    rows = {}
    if OUT.is_file():
        with open(OUT, newline="") as f:
            rows = {(r["variant"], r["task"], int(r["seed"])): r for r in csv.DictReader(f)}
    for run in find_runs(root):
        if not run.finished:
            continue
        _, values = run.curve()
        variant = run.method.split("/")[0]  # <variant>/<agent>: the variant names the setting and the method
        rows[(variant, run.task, run.seed)] = {"variant": variant, "task": run.task, "seed": run.seed,
                                               "final": f"{values[-1]:.4f}", "best": f"{max(values):.4f}",
                                               "frames": run.num_train_frames}
    OUT.parent.mkdir(exist_ok=True)
    with open(OUT, "w", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        writer.writeheader()
        for key in sorted(rows):
            writer.writerow(rows[key])
    groups = {}
    for (variant, task, seed), row in sorted(rows.items()):
        groups.setdefault((task, variant.split("_", 1)[1]), []).append((seed, float(row["final"]), float(row["best"])))
    print("| task | method | seeds | final (per seed) | best |")
    print("|---|---|---|---|---|")
    for (task, method), seeds in sorted(groups.items()):
        finals = " ".join(f"{final:.0f}" for _, final, _ in seeds)
        print(f"| `{task}` | {method} | {len(seeds)} | {np.mean([s[1] for s in seeds]):.1f} ({finals}) | "
              f"{np.mean([s[2] for s in seeds]):.1f} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/fidelity")
