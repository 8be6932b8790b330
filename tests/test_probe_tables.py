"""benchmarks/probe_study_tables.py: the probe study's tables, from probe.json rows and the runs' CSV logs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # each test runs the script in a subprocess (its imports take seconds)

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "probe_study_tables.py"
AGENTS = ("drqv2", "srl", "dbc", "kemertas", "mico", "simsr", "rap", "deepmdp")


def figures(task_r2, value_alignment=0.5):
    return {"dims": 50, "task_r2": task_r2, "leakage_r2": 0.9, "effective_rank": 10.0, "spread": 1.0,
            "saturation": None, "state_alignment": 0.5, "value_alignment": value_alignment}


def slice_rows(path, task, seed, r2_of):
    """One seed's slice: every method at every N_m, an untrained row at frame 0 and the final row."""
    rows = []
    for n in (1, 2, 3):
        for agent in AGENTS:
            method = f"{task}_noise_dims{n}/{agent}_sac"
            run = f"runs/probe_study/{method}/seed{seed}".replace(f"/{agent}_sac", f"/gym/x/{agent}_sac")
            final = figures(r2_of(n, agent), None if (agent, seed) == ("dbc", 1) else 0.5)
            rows += [{"run": run, "method": method, "task": "gym/x", "seed": seed, "frame": frame,
                      "encoder": final, "latent": latent} for frame, latent in ((0, figures(0.0)), (8000, final))]
    path.write_text(json.dumps(rows))
    return str(path)


def tables(*args):
    done = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()


def test_a_task_table_is_the_mean_over_seeds_of_final_rows_with_each_seeds_value(tmp_path):
    first = slice_rows(tmp_path / "s1.json", "pendulum", 1, lambda n, a: 0.6 if a == "srl" else 1.0)
    second = slice_rows(tmp_path / "s2.json", "pendulum", 2, lambda n, a: 0.8 if a == "srl" else 1.0)
    for n in (1, 2, 3):
        for agent in AGENTS:
            for seed, ret, rewards in ((1, 130.0, "1,0,1"), (2, 0.5, "0,0,0")):
                run = tmp_path / f"runs/pendulum_noise_dims{n}/gym/x/{agent}_sac/seed{seed}"
                run.mkdir(parents=True)
                (run / "eval.csv").write_text(f"frame,episode_reward\n0,0.0\n12000,{ret}\n")
                (run / "train.csv").write_text("frame,episode_reward\n" + "".join(
                    f"{200 * k},{r}\n{200 * k + 1},\n" for k, r in enumerate(rewards.split(","), 1)))
    lines = tables("task", "pendulum", first, second, "--runs", str(tmp_path / "runs"))
    srl_r2 = next(l for l in lines if l.startswith("| 2 | task R^2 |")).split(" | ")[3]
    assert srl_r2 == "0.70 (0.60, 0.80)"  # the frame-0 rows (R^2 0) count for nothing
    dbc_value = next(l for l in lines if l.startswith("| 3 | value alignment |")).split(" | ")[4]
    assert dbc_value == "0.50 (-, 0.50)"  # seed 1's critic gave one value: the mean of the seeds that have one
    assert next(l for l in lines if l.startswith("| 1 | final evaluation return |")).split(" | ")[2] == "65 (130, 0.5)"
    rewarded = next(l for l in lines if l.startswith("| 1 | training episodes with a reward |")).split(" | ")[2]
    assert rewarded == "2, 0 of 3"  # train.csv's rows without an episode_reward are not episodes
    assert not any(l.startswith("| 1 | distractor leakage") for l in lines)  # N_m = 1 has no distractors


def test_the_summary_averages_the_settings_with_distractors_per_task(tmp_path):
    cartpole = slice_rows(tmp_path / "c.json", "cartpole", 1, lambda n, a: {1: 0.0, 2: 0.6, 3: 0.8}[n])
    pendulum = slice_rows(tmp_path / "p.json", "pendulum", 1, lambda n, a: {1: 0.0, 2: 0.9, 3: 1.0}[n])
    srl = next(l for l in tables("summary", cartpole, pendulum) if l.startswith("| SRL |"))
    assert srl.split(" | ")[1] == "0.70 / 0.95"  # N_m = 2 and 3 only; N_m = 1's R^2 of 0 is left out


def test_compare_gives_each_method_an_interval_and_its_difference_from_the_one_named(tmp_path):
    """RevBis' slice: 3 seeds a side on one pool. Means by hand: the exact bootstrap of 27 resamples of
    (0.9, 0.8, 1.0) runs from 0.80 to 1.00; RevBis - SAC alone = 0.3 with Welch (both variances 0.01, df 4)
    0.3 +- 2.776 * 0.0816 = [0.07, 0.53]; the split observed is the most extreme of 20, twice: p = 0.1."""
    r2 = {("revbis", 1): 0.9, ("revbis", 2): 0.8, ("revbis", 3): 1.0,
          ("drqv2", 1): 0.5, ("drqv2", 2): 0.6, ("drqv2", 3): 0.7}
    rows = []
    for (agent, seed), value in r2.items():
        method = f"cartpole_noise_dims2/{agent}_sac"
        run = f"runs/probe_study/cartpole_noise_dims2/gym/x/{agent}_sac/seed{seed}"
        rows += [{"run": run, "method": method, "task": "gym/x", "seed": seed, "frame": frame, "encoder": latent,
                  "latent": latent} for frame, latent in ((0, figures(0.0)), (8000, figures(value)))]
    (tmp_path / "slice.json").write_text(json.dumps(rows))
    lines = tables("compare", "cartpole", str(tmp_path / "slice.json"), "--nm", "2", "--against", "revbis")
    assert "exact bootstrap (27 equally likely resamples)" in lines[0]
    r2_rows = {l.split(" | ")[1]: l for l in lines if l.startswith("| task R^2 |")}
    assert r2_rows["RevBis"] == "| task R^2 | RevBis | 3 | 0.90 [0.80, 1.00] | 0.90 0.80 1.00 | - | - | - | - |"
    assert r2_rows["SAC alone (none)"] == ("| task R^2 | SAC alone (none) | 3 | 0.60 [0.50, 0.70] | 0.50 0.60 0.70 | "
                                           "+0.30 | [0.07, 0.53] | 0.1 | not separated (p cannot go below 0.1 at "
                                           "these seeds) |")
    failed = subprocess.run([sys.executable, str(SCRIPT), "compare", "cartpole", str(tmp_path / "slice.json"),
                             "--against", "dbc"], capture_output=True, text=True)
    assert failed.returncode == 1 and "no such method in these rows; they have drqv2, revbis" in failed.stderr
