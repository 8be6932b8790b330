"""benchmarks/pixels_mechanism.py's tables on rows written by hand: the questions on the figures and on each run's
change since its seed's initial weights, which every row of a seed shares."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from srl.analysis.stats import compare

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "pixels_mechanism.py"
spec = importlib.util.spec_from_file_location("pixels_mechanism", SCRIPT)
pixels_mechanism = importlib.util.module_from_spec(spec)
spec.loader.exec_module(pixels_mechanism)

# spread of z at frame 0 (the seed's) and at 20k (the run's), for seeds 1-3
START = {1: 0.25, 2: 0.32, 3: 0.40}
END = {"drqv2": {1: 0.013, 2: 0.016, 3: 0.020}, "srl": {1: 0.66, 2: 0.50, 3: 0.90}}


def figures(spread, r2=0.3):
    return {"dims": 50, "task_r2": r2, "leakage_r2": None, "effective_rank": 30.0, "spread": spread,
            "saturation": 0.0, "state_alignment": 0.1, "value_alignment": 0.2}


def seed_file(tmp_path, seed, start_of=lambda row, seed: START[seed]):
    rows = []
    for row, ends in END.items():
        for frame, spread in ((0, start_of(row, seed)), (20000, ends[seed])):
            rows.append({"run": f"runs/probe_pixels/{row}/seed{seed}", "method": row, "seed": seed, "frame": frame,
                         "row": row, "rewarded_episodes": 0, "final_return": 0.0, "last3_return": 0.0,
                         "latent": figures(spread), "encoder": {**figures(1.0, r2=0.25 + 0.1 * seed), "pca": 256}})
    path = tmp_path / f"probe_pixels_seed{seed}.json"
    path.write_text(json.dumps(rows))
    return path


def question_line(text, table_title, figure_name):
    part = text[text.index(table_title):]
    return next(line for line in part.splitlines() if f"| {figure_name} |" in line)


def test_the_questions_on_the_change_since_the_seeds_initial_weights(tmp_path):
    paths = [seed_file(tmp_path, seed) for seed in (1, 2, 3)]
    text = pixels_mechanism.table(paths)
    assert "| 2 | 0.320 | 30.0 | 0.000 | 0.300 | 0.450 | 0.100 | 0.200 |" in text  # seed 2's initial figures
    srl, drqv2 = ([END[row][k] for k in (1, 2, 3)] for row in ("srl", "drqv2"))
    raw = compare(srl, drqv2)
    change = compare([END["srl"][k] - START[k] for k in (1, 2, 3)], [END["drqv2"][k] - START[k] for k in (1, 2, 3)])
    # the difference of mean changes is the difference of means (the start is shared); the intervals are not
    assert np.isclose(raw.difference, change.difference)
    line = question_line(text, "The questions, at 20k", "z spread: srl - drqv2")
    assert f"| {raw.difference:+.3f} | 3 / 3 |" in line and f"[{raw.welch[0]:+.3f}, {raw.welch[1]:+.3f}]" in line
    line = question_line(text, "change from its seed's initial weights", "z spread: srl - drqv2")
    assert f"[{change.welch[0]:+.3f}, {change.welch[1]:+.3f}]" in line and f"{change.p:.2g}" in line
    assert raw.welch != change.welch


def test_rows_of_one_seed_that_start_apart_are_refused(tmp_path):
    path = seed_file(tmp_path, 1, start_of=lambda row, seed: START[seed] + (0.01 if row == "srl" else 0.0))
    with pytest.raises(SystemExit, match="seed 1: drqv2 and srl start from other weights"):
        pixels_mechanism.table([path])
