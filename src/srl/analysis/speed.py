"""Where a run's time went, from its train.csv: frames per hour and the seconds of each part of the loop.

A train.csv row is an episode; the rows of one round (an episode on every environment, stepped together)
carry that round's ``frames_per_hour`` and ``time_*`` columns, so a round's wall seconds are its frames over
its rate.
"""

import csv

PARTS = ("env", "render", "act", "update")


def speed(train_csv, after_frame=0, skip=0):
    """{"frames", "seconds", "frames_per_hour", "env_s", "render_s", "act_s", "update_s"} over the rounds that
    start at or after ``after_frame`` (the seed phase's frames, to time the learning phase alone), less the first
    ``skip`` of those (the one whose first update compiles, say). Rows written before these columns existed (a run
    resumed across versions) are left out."""
    with open(train_csv, newline="") as f:
        table = [row for row in csv.DictReader(f) if row.get("frames_per_hour")]
    rounds = {}
    for row in table:
        key = (row["frames_per_hour"], *(row[f"time_{part}"] for part in PARTS))
        rounds.setdefault(key, []).append((int(row["frame"]), int(row["episode_length"])))
    frames, seconds, parts = 0, 0.0, dict.fromkeys(PARTS, 0.0)
    for (rate, *times), episodes in rounds.items():
        lengths = [length for _, length in episodes]
        if max(frame for frame, _ in episodes) - sum(lengths) < after_frame:  # the round began before it
            continue
        if skip > 0:
            skip -= 1
            continue
        frames += sum(lengths)
        seconds += sum(lengths) / float(rate) * 3600
        for part, value in zip(PARTS, times):
            parts[part] += float(value)
    return {"frames": frames, "seconds": seconds, "frames_per_hour": frames / seconds * 3600 if seconds else 0.0,
            **{f"{part}_s": value for part, value in parts.items()}}
