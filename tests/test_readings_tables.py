"""benchmarks/readings_tables.py: the readings screen's rows from run directories on disk, and its table."""

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from srl.analysis.stats import bootstrap_interval, compare, equivalent

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "readings_tables.py"
pytestmark = pytest.mark.slow  # rliable and a script process: seconds a test
TASK = "dmc/cartpole_swingup"


def fake_run(root, reading, agent, seed, returns, update_seconds=(1.5, 2.5), updates=800, frames_per_eval=10000,
             untimed=0, logged=None):
    """A run directory as `srl sweep experiment=srl_readings` lays it out: config.yaml, eval.csv, train.csv (its
    first ``untimed`` rounds written before the timing columns existed, as in a run resumed across versions;
    ``logged``: {column: a value or "" per round}, SRL's own log)."""
    logged = logged or {}
    run = root / reading / "dmc" / "cartpole_swingup" / agent / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({
        "task_name": TASK, "seed": seed, "num_eval_episodes": 5, "experiment": reading,
        "num_train_frames": frames_per_eval * len(returns), "agent": {"name": agent}}))
    with open(run / "eval.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["frame", "episode_reward"])
        writer.writerows([(frames_per_eval * (k + 1), r) for k, r in enumerate(returns)])
    rounds = len(update_seconds) + untimed
    with open(run / "train.csv", "w", newline="") as f:  # one episode a round, as with one environment
        writer = csv.writer(f)
        writer.writerow(["frame", "update", "episode_length", "frames_per_hour", "time_env", "time_render",
                         "time_act", "time_update", *logged])
        for k in range(rounds):
            timing = [3.6e6, 0.1, 0, 0.2, update_seconds[k - untimed]] if k >= untimed else [""] * 5
            writer.writerow([1000 * (k + 1), updates * (k + 1) // rounds, 1000, *timing,
                             *(values[k] for values in logged.values())])
    return run


def script(*args):
    """The script's main in this process (conftest.main_here); the refusal below runs it as a real process."""
    from conftest import main_here

    return main_here(SCRIPT, *args)


def line_of(text, *words):
    return next(x for x in text.splitlines() if all(w in x for w in words))


def test_rows_table_and_follow_up_rule_by_hand(tmp_path):
    runs = tmp_path / "srl_readings"
    readings = {  # reading: (agent, final return by seed)
        "drqv2": ("drqv2", {1: 800.0, 2: 850.0, 3: 900.0}),
        "default": ("srl", {1: 500.0, 2: 600.0, 3: 700.0}),
        "coef05": ("srl", {1: 820.0, 2: 860.0, 3: 880.0}),  # inside DrQ-v2's interval, far above the default
        "T1": ("srl", {1: 950.0, 2: 960.0, 3: 970.0}),  # above DrQ-v2's interval: it does not slow the backbone
        "coef01": ("srl", {1: 640.0, 2: 660.0, 3: 680.0}),  # 60 above the default, sample std 20: picked
        "eps_nll": ("srl", {1: 598.0, 2: 616.0, 3: 634.0}),  # 16 above, sample std 18 (population 14.7): not
        "margin_only": ("srl", {1: 100.0, 2: 110.0, 3: 120.0, 4: 500.0, 5: 10.0}),  # five: the IQM is not the mean
        "coef0": ("srl", {1: 840.0, 2: 850.0, 3: 860.0}),  # a control: the rule would pick it, the follow-up does not
    }
    for reading, (agent, finals) in readings.items():
        for seed, final in finals.items():
            timing = dict(update_seconds=(0.9, 1.1), updates=1000) if reading == "drqv2" else {}
            fake_run(runs, reading, agent, seed, [990.0 if reading == "margin_only" else 10.0, final], **timing)
    fake_run(runs, "T3", "srl", 1, [5.0])  # unfinished: no final return, no row in the table
    (runs / "T3" / "dmc" / "cartpole_swingup" / "srl" / "seed1" / "config.yaml").write_text(yaml.safe_dump({
        "task_name": TASK, "seed": 1, "num_eval_episodes": 5, "experiment": "T3", "num_train_frames": 60000,
        "agent": {"name": "srl"}}))
    out = tmp_path / "rows.csv"
    script("rows", runs, out)
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 7 + 5 + 1
    row = next(r for r in rows if r["reading"] == "margin_only" and r["seed"] == "2")
    assert (float(row["final_return"]), float(row["best_return"]), row["frames"]) == (110.0, 990.0, "20000")
    assert float(row["ms_per_update"]) == pytest.approx(1000 * (1.5 + 2.5) / 800)  # 5 ms
    assert float(next(r for r in rows if r["reading"] == "drqv2")["ms_per_update"]) == pytest.approx(2.0)

    probes = []  # as srl probe names runs: a lone run by its agent folder, so the reading comes from its path
    for reading, agent, spread in (("drqv2", "drqv2", 0.2), ("default", "srl", 0.8)):
        for seed in (1, 2, 4):  # seed 4 is no seed of these rows: left out of their means
            for frame in ((10000, 20000) if seed == 1 else (20000,)):  # each run's latest frame counts
                probes.append({"run": f"runs/srl_readings/{reading}/dmc/cartpole_swingup/{agent}/seed{seed}",
                               "method": agent, "task": TASK, "seed": seed, "frame": frame, "encoder": {},
                               "latent": {"spread": spread * seed if frame == 20000 else 99.0, "effective_rank": 12.0,
                                          "saturation": 0.1 * seed, "value_alignment": 0.5, "task_r2": None}})
    probe_json = tmp_path / "probe.json"
    probe_json.write_text(json.dumps(probes))
    text = script("table", out, "--reps", "500", "--probe", probe_json, "--protocol", "final")
    assert "T3" not in text
    lines = text.splitlines()
    order = [next(k for k, x in enumerate(lines) if f"| {name} |" in x)
             for name in ("drqv2", "default", "T1", "coef01", "coef05", "eps_nll", "margin_only")]
    assert order == sorted(order)  # the backbone, the default, then the readings by name
    first = line_of(text, "| default | 3 |")
    assert "| 600 [" in first and "500 600 700" in first and "| 5.0 |" in first
    assert first.endswith(f"| {0.8 * 1.5:.2f} | 12.0 | 0.15 | 0.50 | - |")  # spread: seeds 1 and 2 at their last frame
    assert line_of(text, "| drqv2 | 3 |").endswith(f"| 2.0 | {0.2 * 1.5:.2f} | 12.0 | 0.15 | 0.50 | - |")
    assert line_of(text, "| coef05 | 3 |").endswith("| - | - | - | - | - |")  # not probed
    five = line_of(text, "| margin_only | 5 |")
    low, high, _ = bootstrap_interval([100, 110, 120, 500, 10])  # the exact bootstrap's 3,125 resamples
    assert f"| 168 [{low:.0f}, {high:.0f}] |" in five

    compared = {tuple(x.split(" | ")[2:4]): x for x in lines
                if x.startswith("| `dmc") and x.split(" | ")[3] in ("DrQ-v2", "default")}
    assert not any(reading == "drqv2" for reading, _ in compared)  # the backbone is not compared with itself
    c = compare([100, 110, 120, 500, 10], [800, 850, 900])
    behind = compared["margin_only", "DrQ-v2"]  # 5 against 3: 56 splits, the observed one alone as extreme
    assert f"| {168 - 850:+.0f} | [{c.bootstrap[0]:+.0f}, {c.bootstrap[1]:+.0f}] |" in behind
    assert f"| {1 / 56:.2g} | separated (behind) |" in behind
    assert behind.endswith("| a control, not followed up (the rule alone: no) |")
    assert compared["coef0", "DrQ-v2"].endswith("| a control, not followed up (the rule alone: yes: inside DrQ-v2's "
                                                "interval or above; above the default by more than its spread) |")
    assert "inside DrQ-v2's interval" in compared["coef05", "DrQ-v2"]
    # 3 against 3 is never separated, however far apart: the permutation p cannot go below 0.1
    assert "| 0.1 | not separated (p cannot go below 0.1 at these seeds) |" in compared["coef05", "default"]
    assert compared["T1", "DrQ-v2"].endswith("| yes: inside DrQ-v2's interval or above; above the default by more "
                                             "than its spread |")
    assert compared["coef01", "DrQ-v2"].endswith("| yes: above the default by more than its spread |")
    assert compared["eps_nll", "DrQ-v2"].endswith("| no |")
    assert compared["default", "DrQ-v2"].endswith("| no |")


def test_too_few_seeds_untimed_rounds_and_a_seed_twice(tmp_path):
    runs = tmp_path / "g"
    for seed in (1, 2):
        timing = dict(update_seconds=(), untimed=2) if seed == 1 else {}  # seed 1: every round untimed
        fake_run(runs, "drqv2", "drqv2", seed, [100.0 * seed], **timing)
        fake_run(runs, "default", "srl", seed, [90.0 * seed], update_seconds=(2.0,), updates=800, untimed=1)
    out = tmp_path / "rows.csv"
    script("rows", runs, out, "--keep", tmp_path / "kept", "--task", TASK)
    assert len(list((tmp_path / "kept").rglob("eval.csv"))) == 4
    with open(out, newline="") as f:
        ms = {(r["reading"], r["seed"]): r["ms_per_update"] for r in csv.DictReader(f)}
    assert ms[("drqv2", "1")] == "nan"  # nothing timed: no figure, not zero
    assert float(ms[("default", "1")]) == pytest.approx(1000 * 2.0 / 400)  # the timed round's 400 updates only
    text = script("table", out, "--reps", "200")
    assert line_of(text, "| drqv2 | 2 |").endswith("| 5.0 |")  # the mean over the seeds that have a figure
    compared = line_of(text, "| default | DrQ-v2 |")
    assert "too few seeds (2)" in compared and compared.endswith("| too few seeds (2) |")
    assert "SRL's own log" not in text  # no run logged SRL's columns: no such table
    assert "0 rows" in script("rows", runs, tmp_path / "none.csv", "--task", "dmc/cup_catch")
    twice = subprocess.run([sys.executable, str(SCRIPT), "table", str(out), str(out)], capture_output=True,
                           text=True, cwd=ROOT)
    assert twice.returncode != 0 and "appears twice" in twice.stderr


def test_the_follow_ups_table_keeps_its_readings_at_every_seed(tmp_path):
    runs = tmp_path / "srl_readings"
    for seed in (1, 2, 3, 4, 5):
        fake_run(runs, "drqv2", "drqv2", seed, [800.0 + seed])
        fake_run(runs, "default", "srl", seed, [400.0 + seed])
        fake_run(runs, "coef01", "srl", seed, [790.0 + seed])
        if seed <= 3:  # a reading the screen ran and the follow-up did not take
            fake_run(runs, "T3", "srl", seed, [300.0])
    out = tmp_path / "rows.csv"
    script("rows", runs, out)
    text = script("table", out, "--reps", "200", "--reading", "drqv2,default", "--reading", "coef01")
    assert "T3" not in text
    assert "801 802 803 804 805" in line_of(text, "| drqv2 | 5 |")
    assert "[" in line_of(text, "| coef01 | DrQ-v2 |") and "| T3 |" in script("table", out, "--reps", "200")
    wrong = subprocess.run([sys.executable, str(SCRIPT), "table", str(out), "--reading", "coef1"],
                           capture_output=True, text=True, cwd=ROOT)
    assert wrong.returncode != 0 and "no rows of coef1" in wrong.stderr and "Traceback" not in wrong.stderr


def test_last_three_fresh_seeds_equivalence_and_rescoring_old_rows(tmp_path):
    runs = tmp_path / "srl_readings"
    curves = {}
    for seed in range(1, 11):
        curves["drqv2", seed] = [700.0, 790.0 + seed, 800.0 + seed, 810.0 + seed]
        curves["coef01", seed] = [600.0, 780.0 + 2 * seed, 805.0, 790.0 + seed]
        for reading, agent in (("drqv2", "drqv2"), ("coef01", "srl")):
            fake_run(runs, reading, agent, seed, curves[reading, seed])
    out = tmp_path / "rows.csv"
    script("rows", runs, out)
    text = script("table", out, "--seeds", "6,7,8,9,10", "--margin", "100")
    last3 = {key: np.mean(curve[-3:]) for key, curve in curves.items()}
    fresh = [last3["drqv2", seed] for seed in range(6, 11)]
    assert f"| drqv2 | 5 | {np.mean(fresh):.0f} [" in text and "last three evaluations" in text
    assert " ".join(f"{v:.0f}" for v in fresh) in line_of(text, "| drqv2 | 5 |")  # seeds 6-10 only
    ours = [last3["coef01", seed] for seed in range(6, 11)]
    ok, p = equivalent(ours, fresh, 100.0)
    assert ok and f"| yes (p {p:.2g}) |" in line_of(text, "| coef01 | DrQ-v2 |")
    final = script("table", out, "--protocol", "final")
    assert f"| drqv2 | 10 | {np.mean([810.0 + s for s in range(1, 11)]):.0f} [" in final
    # rows written before last3_return existed: refused under last3 until rescore fills them from the kept runs
    script("rows", runs, tmp_path / "old.csv", "--keep", tmp_path / "kept")
    with open(tmp_path / "old.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    fields = [k for k in rows[0] if k != "last3_return"]
    with open(tmp_path / "old.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    refused = subprocess.run([sys.executable, str(SCRIPT), "table", str(tmp_path / "old.csv")], capture_output=True,
                             text=True, cwd=ROOT)
    assert refused.returncode != 0 and "has no last3_return" in refused.stderr and "Traceback" not in refused.stderr
    assert "0 rows had no kept run" in script("rescore", tmp_path / "old.csv", "--kept", tmp_path / "kept")
    assert script("table", tmp_path / "old.csv") == script("table", out)


def test_srls_own_log_at_the_end_of_training_by_hand(tmp_path):
    """The target, latent distance and saturation columns: the mean of the last tenth of the rounds that logged
    each (rounds before the first update log nothing), then over seeds; "-" where no seed logged a column."""
    runs, rounds = tmp_path / "g", 20
    for seed in (1, 2, 3):
        fake_run(runs, "drqv2", "drqv2", seed, [800.0], update_seconds=(1.0,) * rounds)  # logs none of them
        fake_run(runs, "default", "srl", seed, [500.0], update_seconds=(1.0,) * rounds, logged={
            "bisim_target": [float(seed * k) for k in range(rounds)],  # 20 rounds: the last 2
            "latent_distance": ["", ""] + [float(k) for k in range(2, rounds)],  # 18 logged: round(1.8) = 2 rounds
            "trunk_saturation": [""] * (rounds - 1) + [0.25 * seed]})  # 1 logged: that one
        fake_run(runs, "latent_head", "srl", seed, [600.0], update_seconds=(1.0,) * rounds, logged={
            "bisim_target": [3.0] * rounds, "latent_distance": [2.0] * rounds, "trunk_saturation": [""] * rounds})
    out = tmp_path / "rows.csv"
    script("rows", runs, out)
    with open(out, newline="") as f:
        rows = {(r["reading"], r["seed"]): r for r in csv.DictReader(f)}
    first = rows[("default", "2")]
    assert float(first["bisim_target"]) == pytest.approx(2 * (18 + 19) / 2)
    assert float(first["latent_distance"]) == pytest.approx((18 + 19) / 2)
    assert float(first["trunk_saturation"]) == pytest.approx(0.5)
    assert rows[("drqv2", "1")]["bisim_target"] == "" and rows[("latent_head", "1")]["trunk_saturation"] == ""
    text = script("table", out, "--reps", "200")
    log = text[text.index("SRL's own log"):]
    assert line_of(log, "| default |").endswith(f"| {2 * 18.5:.3g} | 18.5 | 0.5 |")  # targets 18.5, 37, 55.5
    assert line_of(log, "| latent_head |").endswith("| 3 | 2 | - |")
    assert line_of(log, "| drqv2 |").endswith("| - | - | - |")


def test_curves_draw_every_reading_beside_the_backbone_and_the_default(tmp_path):
    runs = tmp_path / "kept"
    for seed in (1, 2):
        for reading, agent in (("drqv2", "drqv2"), ("default", "srl"), ("T1", "srl"), ("coef0", "srl"),
                               ("my_reading", "srl")):
            fake_run(runs, reading, agent, seed, [100.0 * seed, 200.0 * seed])
    out = tmp_path / "curves.png"
    printed = script("curves", runs, out).splitlines()
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"
    panels = dict(line.split(": ", 1) for line in printed)
    assert panels[f"{TASK}, 20k, the controls"] == "drqv2, default, coef0"
    assert panels[f"{TASK}, 20k, the target"] == "drqv2, default, T1"
    assert panels[f"{TASK}, 20k, other readings"] == "drqv2, default, my_reading"  # a reading no panel names
    assert f"{TASK}, 20k, f_theta and the latent model" not in panels  # none of its readings ran: no panel
    alone = tmp_path / "alone"  # a task where only the backbone and the default ran: one panel, not one a group
    for reading, agent in (("drqv2", "drqv2"), ("default", "srl")):
        fake_run(alone, reading, agent, 1, [100.0, 200.0])
    assert script("curves", alone, tmp_path / "alone.png").splitlines() == [f"{TASK}, 20k, the controls: drqv2, default"]


def test_the_correlation_of_returns_with_the_probe_over_readings_by_hand(tmp_path):
    """Spearman over the rows: returns 100..500 against saturations ranked 5 4 3 1 2 give 1 - 6 * 38 / 120 = -0.9;
    a figure equal in every row (spread here) says nothing and is left out, as is a task with under 5 rows."""
    runs, probes = tmp_path / "g", []
    readings = {"drqv2": 0.5, "default": 0.4, "T1": 0.3, "T3": 0.1, "coef01": 0.2}
    for k, (reading, saturation) in enumerate(readings.items()):
        agent = "drqv2" if reading == "drqv2" else "srl"
        fake_run(runs, reading, agent, 1, [100.0 * (k + 1)])
        probes.append({"run": f"runs/srl_readings/{reading}/dmc/cartpole_swingup/{agent}/seed1", "method": agent,
                       "task": TASK, "seed": 1, "frame": 10000, "encoder": {},
                       "latent": {"spread": 1.0, "effective_rank": 3.0 + k, "saturation": saturation,
                                  "value_alignment": None, "task_r2": None}})
    fake_run(runs / "other", "drqv2", "drqv2", 1, [5.0], frames_per_eval=7000)  # another budget: one row, no line
    (tmp_path / "probe.json").write_text(json.dumps(probes))
    out = tmp_path / "rows.csv"
    script("rows", runs, out)
    text = script("table", out, "--reps", "200", "--probe", tmp_path / "probe.json")
    said = [line for line in text.splitlines() if "Spearman" in line]
    assert len(said) == 1 and "at 10k" in said[0]
    assert said[0].endswith("(rows probed): eff. rank +1.00 (5), saturation -0.90 (5).")


def test_the_rule_for_srls_default_asks_for_intervals_apart_on_every_task(tmp_path):
    """Item 6: a reading replaces the default only where its mean's interval lies wholly above the default's on every
    task and budget both ran; a 3-seed percentile bootstrap of the mean spans about the lowest to the highest seed,
    so these seeds put the intervals apart or not by construction."""
    finals = {  # (task, reading): final return by seed
        ("dmc/cartpole_swingup", "default"): (500, 600, 700), ("dmc/cup_catch", "default"): (100, 110, 120),
        ("dmc/cartpole_swingup", "latent_head"): (900, 910, 920), ("dmc/cup_catch", "latent_head"): (300, 310, 320),
        ("dmc/cartpole_swingup", "coef01"): (900, 910, 920), ("dmc/cup_catch", "coef01"): (110, 115, 120),
        ("dmc/cartpole_swingup", "T1"): (900, 910, 920),  # beside the default on one task only: judged there
        ("dmc/cartpole_swingup", "coef0"): (900, 910, 920), ("dmc/cup_catch", "coef0"): (300, 310, 320),
        ("dmc/cartpole_swingup", "eps_nll"): (900, 910), ("dmc/cup_catch", "eps_nll"): (300, 310, 320),
    }
    out = tmp_path / "rows.csv"
    with open(out, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["task", "reading", "agent", "seed", "final_return", "best_return", "frames",
                         "num_train_frames", "updates", "ms_per_update"])
        for (task, reading), values in finals.items():
            for seed, final in enumerate(values, 1):
                writer.writerow([task, reading, "srl", seed, final, final, 100000, 100000, 1000, 20.0])
    text = script("table", out, "--reps", "500", "--protocol", "final")  # rows without last3_return
    rule = line_of(text, "The rule for SRL's default")
    assert "Passed by `T1`, `latent_head`." in rule  # coef0 passes too, but a control is no reading of SRL
    verdicts = dict(re.findall(r"`(\w+)`: (.*?)(?=; `\w+`: |\.$)", rule.split("the default's: ")[1]))
    assert set(verdicts) == {"T1", "coef01", "eps_nll", "latent_head"}
    assert re.fullmatch(r"above on `dmc/cartpole_swingup` 100k \(9\d\d > [67]\d\d\); "
                        r"not on `dmc/cup_catch` 100k \(11\d <= 1[12]\d\)", verdicts["coef01"])
    assert "not on `dmc/cartpole_swingup` 100k (too few seeds)" in verdicts["eps_nll"]
    only_one = subprocess.run([sys.executable, str(SCRIPT), "table", str(out), "--reps", "500", "--reading",
                               "default,coef01", "--protocol", "final"], capture_output=True, text=True, cwd=ROOT)
    assert "No reading passes it." in only_one.stdout
