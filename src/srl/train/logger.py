"""CSV logs (always) and TensorBoard (``use_tb``), with frames on the x-axis.

A CSV file gains columns when a new key appears (the file is rewritten with the wider header), so rows
logged before the first update and after it share one file. On resume the files are cut back to the rows
the checkpoint had seen, and TensorBoard purges events past the resumed frame.
"""

import csv
import os
from pathlib import Path

FIRST_COLUMNS = ("frame", "step", "update", "episode", "episode_reward", "episode_length")


class CsvLog:
    def __init__(self, path):
        self.path = Path(path)
        self.rows = []
        if self.path.exists():
            with open(self.path, newline="") as f:
                self.rows = list(csv.DictReader(f))
        self.columns = list(self.rows[0].keys()) if self.rows else []

    def __len__(self):
        return len(self.rows)

    def truncate(self, num_rows):
        if num_rows < len(self.rows):
            self.rows = self.rows[:num_rows]
            self._rewrite()

    def write(self, row):
        row = {k: _format(v) for k, v in row.items()}
        self.rows.append(row)
        new = [k for k in row if k not in self.columns]
        if new:
            first = [k for k in FIRST_COLUMNS if k in self.columns or k in row]
            self.columns = first + sorted(set(self.columns + new) - set(first))
            self._rewrite()
        else:
            with open(self.path, "a", newline="") as f:
                csv.DictWriter(f, self.columns).writerow(row)

    def _rewrite(self):
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, self.columns, restval="")
            writer.writeheader()
            writer.writerows(self.rows)
        os.replace(tmp, self.path)


def _format(value):
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float):
        return f"{value:.6g}"
    return value


class Logger:
    def __init__(self, run_dir, use_tb, resume_frame=None):
        self.train = CsvLog(Path(run_dir) / "train.csv")
        self.eval = CsvLog(Path(run_dir) / "eval.csv")
        self._tb = None
        if use_tb:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(Path(run_dir) / "tb"), purge_step=resume_frame)

    def log(self, kind, row):
        getattr(self, kind).write(row)
        if self._tb is not None:
            for key, value in row.items():
                if hasattr(value, "item"):
                    value = value.item()
                # bool is an int too, but not a curve; the CSV's rounding is for the CSV only.
                if key != "frame" and isinstance(value, (int, float)) and not isinstance(value, bool):
                    self._tb.add_scalar(f"{kind}/{key}", value, row["frame"])

    def state(self):
        return {"train_rows": len(self.train), "eval_rows": len(self.eval)}

    def restore(self, state):
        self.train.truncate(state["train_rows"])
        self.eval.truncate(state["eval_rows"])

    def close(self):
        if self._tb is not None:
            self._tb.close()
