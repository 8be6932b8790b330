"""benchmarks/readings_tables.py: the readings screen's rows from run directories on disk, and its table."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "readings_tables.py"
pytestmark = pytest.mark.slow  # subprocesses that import rliable: seconds each
TASK = "dmc/cartpole_swingup"


def fake_run(root, reading, agent, seed, returns, update_seconds=(1.5, 2.5), updates=800, frames_per_eval=10000):
    """A run directory as `srl sweep experiment=srl_readings` lays it out: config.yaml, eval.csv, train.csv."""
    run = root / reading / "dmc" / "cartpole_swingup" / agent / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({
        "task_name": TASK, "seed": seed, "num_eval_episodes": 5, "experiment": reading,
        "num_train_frames": frames_per_eval * len(returns), "agent": {"name": agent}}))
    with open(run / "eval.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["frame", "episode_reward"])
        writer.writerows([(frames_per_eval * (k + 1), r) for k, r in enumerate(returns)])
    with open(run / "train.csv", "w", newline="") as f:  # one episode a round, as with one environment
        writer = csv.writer(f)
        writer.writerow(["frame", "update", "episode_length", "frames_per_hour", "time_env", "time_render",
                         "time_act", "time_update"])
        for k, seconds in enumerate(update_seconds):
            writer.writerow([1000 * (k + 1), updates * (k + 1) // len(update_seconds), 1000, 3.6e6, 0.1, 0, 0.2,
                             seconds])
    return run


def script(*args):
    done = subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return done.stdout


def line_of(text, *words):
    return next(x for x in text.splitlines() if all(w in x for w in words))


def test_rows_table_and_follow_up_rule_by_hand(tmp_path):
    runs = tmp_path / "srl_readings"
    backbone = {1: 800.0, 2: 850.0, 3: 900.0}
    default = {1: 500.0, 2: 600.0, 3: 700.0}
    close = {1: 820.0, 2: 860.0, 3: 880.0}  # inside DrQ-v2's interval
    low = {1: 100.0, 2: 110.0, 3: 120.0}  # below both
    for seed in backbone:
        fake_run(runs, "drqv2", "drqv2", seed, [10.0, backbone[seed]], update_seconds=(0.9, 1.1), updates=1000)
        fake_run(runs, "default", "srl", seed, [20.0, default[seed]])
        fake_run(runs, "coef05", "srl", seed, [30.0, close[seed]])
        fake_run(runs, "margin_only", "srl", seed, [990.0, low[seed]])
    fake_run(runs, "T3", "srl", 1, [5.0])  # unfinished: no final return, no row in the table
    (runs / "T3" / "dmc" / "cartpole_swingup" / "srl" / "seed1" / "config.yaml").write_text(yaml.safe_dump({
        "task_name": TASK, "seed": 1, "num_eval_episodes": 5, "experiment": "T3", "num_train_frames": 60000,
        "agent": {"name": "srl"}}))
    out = tmp_path / "rows.csv"
    script("rows", runs, out)
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 13
    row = next(r for r in rows if r["reading"] == "margin_only" and r["seed"] == "2")
    assert (float(row["final_return"]), float(row["best_return"]), row["frames"]) == (110.0, 990.0, "20000")
    assert float(row["ms_per_update"]) == pytest.approx(1000 * (1.5 + 2.5) / 800)  # 5 ms
    assert float(next(r for r in rows if r["reading"] == "drqv2")["ms_per_update"]) == pytest.approx(2.0)

    probes = []
    for reading, agent, spread in (("drqv2", "drqv2", 0.2), ("default", "srl", 0.8)):
        for seed in (1, 2):  # an earlier frame of seed 1 too: the table takes each run's latest
            frames = (10000, 20000) if seed == 1 else (20000,)
            for frame in frames:
                probes.append({"run": f"runs/{reading}/seed{seed}", "method": f"{reading}/{agent}", "task": TASK,
                               "seed": seed, "frame": frame, "encoder": {},
                               "latent": {"spread": spread * seed if frame == 20000 else 99.0, "effective_rank": 12.0,
                                          "value_alignment": 0.5, "task_r2": None}})
    probe_json = tmp_path / "probe.json"
    probe_json.write_text(json.dumps(probes))
    text = script("table", out, "--reps", "500", "--probe", probe_json)
    assert "T3" not in text
    lines = text.splitlines()
    order = [next(k for k, x in enumerate(lines) if f"| {name} |" in x) for name in ("drqv2", "default", "coef05",
                                                                                     "margin_only")]
    assert order == sorted(order)  # the backbone, the default, then the readings by name
    first = line_of(text, "| default | 3 |")
    assert "| 600 [" in first and "500 600 700" in first and "| 5.0 |" in first
    assert first.endswith(f"| {0.8 * 1.5:.2f} | 12.0 | 0.50 | - |")  # spread: seeds 1 and 2 at their last frame
    assert line_of(text, "| drqv2 | 3 |").endswith(f"| 2.0 | {0.2 * 1.5:.2f} | 12.0 | 0.50 | - |")
    assert line_of(text, "| coef05 | 3 |").endswith("| - | - | - | - |")  # not probed

    compared = line_of(text, "| margin_only |", "], ")
    assert f"{np.mean(list(low.values())) - 850.0:+.0f} [" in compared and "behind" in compared
    assert compared.endswith("| no |")
    follow = [x for x in lines if x.startswith("| `dmc") and "], " in x]
    coef05 = next(x for x in follow if "| coef05 |" in x)
    assert "inside DrQ-v2's interval" in coef05 and "above the default by more than its spread" in coef05
    assert "not separated" in coef05.split("|")[4] and "ahead" in coef05.split("|")[5]
    assert not any("| drqv2 |" in x for x in follow)  # the backbone is not compared with itself


def test_too_few_seeds_and_a_seed_twice(tmp_path):
    runs = tmp_path / "g"
    for seed in (1, 2):
        fake_run(runs, "drqv2", "drqv2", seed, [100.0 * seed])
        fake_run(runs, "default", "srl", seed, [90.0 * seed])
    out = tmp_path / "rows.csv"
    script("rows", runs, out, "--keep", tmp_path / "kept")
    assert len(list((tmp_path / "kept").rglob("eval.csv"))) == 4
    assert "too few seeds (2)" in line_of(script("table", out, "--reps", "200"), "| default |", "[", "too few")
    twice = subprocess.run([sys.executable, str(SCRIPT), "table", str(out), str(out)], capture_output=True,
                           text=True, cwd=ROOT)
    assert twice.returncode != 0 and "appears twice" in twice.stderr
