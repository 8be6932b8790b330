"""benchmarks/fig12_tables.py: per-seed rows from run directories on disk, and the page's table from them."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from srl.analysis.stats import bootstrap_interval, compare

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "fig12_tables.py"
pytestmark = pytest.mark.slow  # rliable and a script process: seconds a test


def fake_run(root, setting, n, method, agent, seed, returns, frames_per_eval=2000):
    """A run directory as `srl sweep experiment=fig12_cpu` lays it out: config.yaml and eval.csv."""
    run = root / f"{setting}_noise_dims{n}_{method}" / "gym" / "continuous_cartpole" / f"{agent}_sac" / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({
        "task_name": "gym/continuous_cartpole", "seed": seed, "noise_dims": n, "num_eval_episodes": 20,
        "num_train_frames": frames_per_eval * len(returns), "agent": {"name": agent}}))
    with open(run / "eval.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["frame", "episode_reward"])
        writer.writerows([(frames_per_eval * (k + 1), r) for k, r in enumerate(returns)])


def script(*args):
    """The script's main in this process (conftest.main_here); the refusal below runs it as a real process."""
    from conftest import main_here

    return main_here(SCRIPT, *args)


def test_rows_and_the_table_by_hand(tmp_path):
    runs = tmp_path / "fig12_cpu"
    ours = {1: 10.0, 2: 20.0, 3: 30.0, 4: 40.0, 5: 200.0}
    theirs = {1: 150.0, 2: 160.0, 3: 170.0, 4: 180.0, 5: 190.0}
    for seed in ours:
        fake_run(runs, "cartpole", 1, "srl_theirs_ir_id", "srl", seed, [5.0, 200.0, ours[seed]])
        fake_run(runs, "cartpole", 1, "kemertas", "kemertas", seed, [1.0, 2.0, theirs[seed]])
    fake_run(runs, "cartpole", 1, "srl_theirs", "srl", 1, [3.0])  # the bare reading: no partner, no comparison
    out = tmp_path / "rows.csv"
    script("rows", runs, out)
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 11
    row = next(r for r in rows if r["method"] == "srl_theirs_ir_id" and r["seed"] == "2")
    assert (float(row["final_return"]), float(row["best_return"]), row["frames"]) == (20.0, 200.0, "6000")
    text = script("table", out, "--protocol", "final")
    line = next(x for x in text.splitlines() if "SRL, their update + IR + ID" in x)
    low, high, _ = bootstrap_interval(list(ours.values()))  # exact: 3,125 resamples
    assert f"| 60.0 [{low:.1f}, {high:.1f}] | 10 20 30 40 200 |" in line
    comparison = next(x for x in text.splitlines() if "with their IR + ID" in x)
    c = compare(list(ours.values()), list(theirs.values()))
    assert f"| {60.0 - 170.0:+.1f} | [{c.bootstrap[0]:+.1f}, {c.bootstrap[1]:+.1f}] |" in comparison
    assert c.separated and comparison.endswith(f"| {c.p:.3g} | separated (theirs ahead) |")  # p = 12 / 252
    last3 = script("table", out)  # the primary score: (5 + 200 + 10) / 3 for seed 1
    mean = np.mean([(5.0 + 200.0 + v) / 3 for v in ours.values()])
    assert f"| {mean:.1f} [" in next(x for x in last3.splitlines() if "SRL, their update + IR + ID" in x)
    assert "| bare |" not in text
    two = tmp_path / "two.csv"  # two seeds a side: an interval, but no verdict
    with open(out, newline="") as f:
        kept = [r for r in csv.DictReader(f) if r["seed"] in ("1", "2")]
    with open(two, "w", newline="") as f:
        writer = csv.DictWriter(f, list(kept[0]))
        writer.writeheader()
        writer.writerows(kept)
    assert "too few seeds (2)" in script("table", two, "--reps", "200")


def test_overlapping_cells_are_not_separated_and_a_seed_twice_is_refused(tmp_path):
    runs = tmp_path / "g"
    for seed, (a, b) in enumerate([(10, 12), (50, 48), (90, 95)], start=1):
        fake_run(runs, "cartpole", 2, "srl_theirs", "srl", seed, [float(a)])
        fake_run(runs, "cartpole", 2, "kemertas_norm_only", "kemertas", seed, [float(b)])
    out = tmp_path / "rows.csv"
    script("rows", runs, out)
    text = script("table", out)
    assert next(x for x in text.splitlines() if "| bare |" in x).endswith(
        "| not separated (p cannot go below 0.1 at these seeds) |")
    twice = subprocess.run([sys.executable, str(SCRIPT), "table", str(out), str(out)], capture_output=True,
                           text=True, cwd=ROOT)
    assert twice.returncode != 0 and "appears twice" in twice.stderr


def test_rows_keep_what_the_plots_read_for_a_later_session(tmp_path):
    runs, kept = tmp_path / "fig12_cpu", tmp_path / "results" / "fig12_cpu_runs"
    for seed in (1, 2):
        fake_run(runs, "cartpole", 1, "kemertas", "kemertas", seed, [1.0, 50.0 * seed])
        fake_run(runs, "cartpole", 2, "srl_theirs", "srl", seed, [3.0, 4.0])
    script("rows", runs, tmp_path / "seed2.csv", "--seed", "2", "--keep", kept)
    copied = sorted(path.relative_to(kept) for path in kept.rglob("*") if path.is_file())
    assert copied == sorted(path.relative_to(runs) for path in runs.rglob("*") if "seed2" in str(path)
                            and path.is_file())
    assert len(copied) == 4  # config.yaml and eval.csv of each of seed 2's two runs, nothing of seed 1
    for path in copied:
        assert (kept / path).read_bytes() == (runs / path).read_bytes()
    plotted = subprocess.run([sys.executable, "-m", "srl.cli", "plot", str(kept), "--split", "noise_dims"],
                             capture_output=True, text=True, cwd=ROOT)
    assert plotted.returncode == 0, plotted.stderr
    assert (kept / "curves.png").is_file()
